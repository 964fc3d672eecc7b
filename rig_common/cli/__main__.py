from rig_common.cli.main import main

raise SystemExit(main())
