"""The test suite, laid out like the package: tests/<stage>/ tests gamma_jax/<stage>/, tests/ itself the top-level
modules (types, assignment, kinematics) and the installed wheel. Every folder is a package (has an __init__.py), so
same-named test files in different folders don't collide and shared builders import as `tests.helpers.<module>`."""
