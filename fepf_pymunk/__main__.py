from fepf_pymunk.cli import main

raise SystemExit(main())
