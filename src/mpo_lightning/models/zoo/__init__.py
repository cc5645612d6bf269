"""The architectures. Every module here is imported with the package, so a new model file
registers its models (``@register_model``) just by being here."""

import importlib
import pkgutil

for _module in pkgutil.iter_modules(__path__):
    importlib.import_module(f"{__name__}.{_module.name}")
