from rigkit.cli.main import main

raise SystemExit(main())
