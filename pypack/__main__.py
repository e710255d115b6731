"""``python -m pypack``: the ``pypack`` command."""


from .cli import entry

entry()
