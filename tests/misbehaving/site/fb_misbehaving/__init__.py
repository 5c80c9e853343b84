"""A followbench plugin whose planners misbehave in every way the runner must contain.

Installed for the tests as a fake distribution (``fb-misbehaving``, this folder's
``*.dist-info``) on ``sys.path`` / ``PYTHONPATH``; see tests/misbehaving/conftest.py.
"""
