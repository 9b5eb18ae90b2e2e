"""``python -m sold_agent`` is the ``sold-agent`` command."""

from sold_agent.cli import main

if __name__ == "__main__":
    main()
