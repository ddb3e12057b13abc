from groundstation.processes import take_batch_scheduling

take_batch_scheduling()  # before anything starts a thread

from groundstation.cli import main  # noqa: E402

raise SystemExit(main())
