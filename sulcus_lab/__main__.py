from sulcus_lab.cli import main

raise SystemExit(main())
