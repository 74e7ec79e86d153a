from bqlmj.train import main

raise SystemExit(main())
