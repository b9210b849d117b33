"""``python -m clfx.cli``: the ``clfx`` command."""
from clfx.cli import main

main()
