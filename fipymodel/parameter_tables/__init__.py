"""The scene parameters the balances and the solvers use, declared as data.

The balances and solvers check their values with these
:class:`~fipymodel.parameter.Parameter` objects, and the scene's table
(``scenes/parameters.py``) collects the same objects: both import them from
here, a floor below both, so that a scene imports no balance or solver.
"""
