"""The libraries and the service, lowest layer first: ``dem`` < ``rve`` < ``db`` (a sibling
top folder) < ``worker`` and ``training`` < ``inference``; ``contracts`` and the modules
``cli_common``, ``toml_config``, ``executor`` and ``stepping`` are leaves any layer may import
(docs/architecture.md)."""
