from colmar.app.cli import main

raise SystemExit(main())
