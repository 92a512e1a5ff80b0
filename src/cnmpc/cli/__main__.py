from cnmpc.cli import main

raise SystemExit(main())
