"""The paper's three tasks: dynamics as compiled functions and Gymnasium environments."""
