"""The one renderer of emitted C: codegen/templates/*.in filled by string.Template.

A template names every value it needs as ``$name`` (``$$`` is a literal
dollar). Rendering is strict both ways: a value the template does not use,
or a placeholder no value fills, is an error, so a template and the emitter
that fills it cannot drift apart silently.
"""

from __future__ import annotations

from importlib import resources
from string import Template

from robot.errors import GenerationError

TEMPLATES = "templates"


def template_text(name: str) -> str:
    return resources.files(__package__).joinpath(TEMPLATES, name).read_text()


def render(template: str, /, **values: object) -> str:
    """The template ``codegen/templates/<template>`` with every ``$key`` replaced by ``str(values[key])``."""
    name = template
    t = Template(template_text(name))
    if not t.is_valid():
        raise GenerationError(f"template {name}: a '$' that is neither $$ nor a $name")
    wanted = set(t.get_identifiers())
    missing, extra = sorted(wanted - set(values)), sorted(set(values) - wanted)
    if missing or extra:
        raise GenerationError(f"template {name}: no value for {missing}, no placeholder for {extra}")
    return t.substitute({k: str(v) for k, v in values.items()})
