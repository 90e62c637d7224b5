from colmar.cli import main

raise SystemExit(main())
