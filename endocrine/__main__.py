"""``python -m endocrine``: the command line."""
from endocrine.lab.cli import main

main()
