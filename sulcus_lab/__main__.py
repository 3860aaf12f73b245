from sulcus_lab.cli.app import main

raise SystemExit(main())
