"""``python -m rpcl``: the same command line as ``rpcl``."""

from rpcl.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
