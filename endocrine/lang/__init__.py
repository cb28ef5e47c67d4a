"""The language: sources, the Lark front end, name resolution, the IR, the dependency graph,
static analysis, checks, the builtins table, formatting, pictures of a model and the language
server. Imports only the base modules at endocrine's root (``_gc``, ``_resources``,
``_version``, ``outputs``, ``progress``, ``style``) and itself. See docs/architecture.md.
"""
