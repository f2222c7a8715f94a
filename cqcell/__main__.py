"""``python -m cqcell``: the same command line as the ``cqcell`` script."""

from .cli import main_exit

main_exit()
