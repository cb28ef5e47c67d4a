"""The back end: one lowering of the IR to target-neutral statements (:mod:`.lowering`), one
table of built-in functions (:mod:`.builtins`), and one printer per target, found through the
``endocrine.targets`` entry points (:mod:`.registry`)."""
