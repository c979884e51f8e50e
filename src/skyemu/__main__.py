"""``python -m skyemu`` = the ``skyemu`` command."""

from skyemu.cli import main

main()
