from sold_envs.cli import main

raise SystemExit(main())
