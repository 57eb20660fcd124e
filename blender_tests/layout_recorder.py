"""A recording stand-in for ``bpy.types.UILayout``, for calling panels' and
menus' ``draw()`` in background mode (there is no real layout without a
window). The only stand-in the UI tests use: everything else is the real
Blender.

Every call is recorded as an :class:`Item` in a tree of sub-layouts. The
recorder checks against the real RNA as it goes:

- ``prop(data, name)``: ``name`` is a property of ``data.bl_rna``;
- ``operator(idname)``: the operator is registered; properties set on the
  returned object exist on the operator;
- ``menu(name)``: a registered ``bpy.types.Menu``;
- every ``icon=`` is one of Blender's icon names;
- attributes set on a layout (``enabled``, ``alert``, ...) exist on
  ``UILayout``, and a keyword argument exists on that ``UILayout`` method.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import bpy

_ICONS = set(bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items.keys())
_LAYOUT_PROPS = set(bpy.types.UILayout.bl_rna.properties.keys())


def _check_kwargs(method: str, kwargs: dict):
    func = bpy.types.UILayout.bl_rna.functions[method]
    names = set(func.parameters.keys())
    for key in kwargs:
        assert key in names, f"UILayout.{method}() has no argument {key!r}"
    icon = kwargs.get("icon")
    if icon is not None:
        assert icon in _ICONS, f"unknown icon {icon!r}"


@dataclass
class Item:
    kind: str                     # "prop", "operator", "label", "menu", "separator", "layout"
    layout: "Recorder"            # the layout it was drawn into
    data: object = None
    name: str = ""                # property name, operator idname, menu name, label text
    kwargs: dict = field(default_factory=dict)
    props: object = None          # operator properties stand-in

    @property
    def text(self):
        return self.kwargs.get("text", self.name if self.kind == "label" else "")

    @property
    def enabled(self) -> bool:
        """False if this item or any layout above it was disabled."""
        return self.layout.effective("enabled")


class OperatorProps:
    """What ``layout.operator()`` returns: checks each property set."""

    def __init__(self, idname):
        module, name = idname.split(".")
        op = getattr(getattr(bpy.ops, module), name)
        self.__dict__["_idname"] = idname
        self.__dict__["_rna"] = op.get_rna_type()
        self.__dict__["_values"] = {}

    def __setattr__(self, key, value):
        assert key in self._rna.properties, f"operator {self._idname} has no property {key!r}"
        self._values[key] = value

    def __getattr__(self, key):
        try:
            return self.__dict__["_values"][key]
        except KeyError:
            raise AttributeError(key) from None


class Recorder:
    """Stands in for a ``UILayout``."""

    def __init__(self, parent=None, kind="root", kwargs=None):
        self.__dict__.update(_parent=parent, _kind=kind, _kwargs=kwargs or {}, _attrs={}, items=[])

    # -- attributes (enabled, active, alert, scale_y, use_property_split, ...)
    def __setattr__(self, key, value):
        assert key in _LAYOUT_PROPS, f"UILayout has no attribute {key!r}"
        self._attrs[key] = value

    def __getattr__(self, key):
        if key in _LAYOUT_PROPS:
            return self.__dict__["_attrs"].get(key, True if key in ("enabled", "active") else None)
        raise AttributeError(key)

    def effective(self, key) -> bool:
        layout = self
        while layout is not None:
            if layout._attrs.get(key, True) is False:
                return False
            layout = layout._parent
        return True

    # -- sub-layouts
    def _sub(self, kind, kwargs):
        _check_kwargs(kind, kwargs)
        sub = Recorder(self, kind, kwargs)
        self.items.append(Item("layout", self, sub, kind, kwargs))
        return sub

    def row(self, **kw):
        return self._sub("row", kw)

    def column(self, **kw):
        return self._sub("column", kw)

    def box(self, **kw):
        return self._sub("box", kw)

    def split(self, **kw):
        return self._sub("split", kw)

    # -- leaves
    def prop(self, data, property, **kw):
        _check_kwargs("prop", kw)
        assert data is not None, f"prop({property!r}) on None"
        assert property in data.bl_rna.properties, f"{data.bl_rna.identifier} has no property {property!r}"
        self.items.append(Item("prop", self, data, property, kw))

    def operator(self, operator, **kw):
        _check_kwargs("operator", kw)
        props = OperatorProps(operator)
        self.items.append(Item("operator", self, None, operator, kw, props))
        return props

    def label(self, **kw):
        _check_kwargs("label", kw)
        self.items.append(Item("label", self, None, kw.get("text", ""), kw))

    def menu(self, menu, **kw):
        _check_kwargs("menu", kw)
        assert isinstance(getattr(bpy.types, menu, None), type) and issubclass(getattr(bpy.types, menu),
                                                                                 bpy.types.Menu), menu
        self.items.append(Item("menu", self, None, menu, kw))

    def separator(self, **kw):
        _check_kwargs("separator", kw)
        self.items.append(Item("separator", self, None, "", kw))

    # -- queries for the tests
    def walk(self):
        for item in self.items:
            yield item
            if item.kind == "layout":
                yield from item.data.walk()

    def find(self, kind, name=None, data=None):
        return [i for i in self.walk() if i.kind == kind and (name is None or i.name == name)
                and (data is None or i.data == data)]

    def one(self, kind, name=None, data=None) -> Item:
        found = self.find(kind, name, data)
        assert len(found) == 1, f"expected one {kind} {name!r}, found {len(found)}"
        return found[0]

    def labels(self):
        return [i.name for i in self.walk() if i.kind == "label"]

    def has_label(self, text_part: str) -> bool:
        return any(text_part in t for t in self.labels())


class FakeSelf:
    """The ``self`` a panel's or menu's ``draw`` sees: ``.layout`` plus the
    class's own attributes (``bl_idname``, ``preset_operator``, ...)."""

    def __init__(self, cls, layout):
        self._cls = cls
        self.layout = layout

    def __getattr__(self, key):
        return getattr(self._cls, key)


def draw(cls, context=None, method="draw") -> Recorder:
    layout = Recorder()
    getattr(cls, method)(FakeSelf(cls, layout), context or bpy.context)
    return layout
