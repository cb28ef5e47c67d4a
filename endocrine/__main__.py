"""``python -m endocrine``: the command line."""
from .cli import main

main()
