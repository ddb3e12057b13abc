"""Declarative missions: a YAML file names the contexts, transitions, sentinels and parameters.

The thesis' future-work "configuration tool" (7.1): a new mission, or a variant of one, without
code changes. Behaviour stays in Python — the file's ``behaviour:`` keys name classes in a
:class:`Registry` the mission's package provides — while everything that is configuration lives
in the file: the transition tables, the default contexts, the sentinel rules (safe expressions
of ``expr.py``, or facts inferred by the CLIPS rules in the file's ``rules:``), the objective,
the input facts with their start values, and the parameters. The format::

    mission: NAME
    parameters: {NAME: VALUE, ...}          # constants for expressions and behaviours
    facts: {NAME: START_VALUE, ...}         # the input facts the mission reads
    rules: |                                # optional CLIPS defrules (rules.py subset)
      (defrule ...)
    objective: {done: EXPR, failed: EXPR}   # failed is optional
    default: CONTEXT
    transitions: {CONTEXT: [CONTEXT, ...]}  # ordered: the first whose sentinel fires wins
    contexts:
      CONTEXT:
        behaviour: REGISTRY_NAME
        params: {ARG: VALUE or $PARAMETER}  # keyword arguments of the behaviour class
        sentinels: {NAME: EXPR, NAME: {inferred: FACT}}
        sub_contexts: {default: ..., transitions: ..., contexts: ...}   # same shape, one level down

The file is read once, at load, into a :class:`MissionSpec`; every error names the file, the
line (from YAML's node marks) and the element, e.g. ``mapping.yaml:41: contexts.Explore.
sentinels.ready: unknown fact or parameter 'batery'``. ``MissionSpec.build()`` then makes fresh
context instances per agent. Rejected: CLIPS constructs as the file format (unreadable for
transition tables), and ``yaml.safe_load`` (loses the line numbers the errors need).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import yaml

from companion.cxbr.context import Context, ContextSet
from companion.cxbr.errors import CxbrError, MissionFileError, RuleSyntaxError
from companion.cxbr.facts import FACT_NAME, RESERVED_FACTS, FactError, Value, check_value
from companion.cxbr.mission import Mission, Objective
from companion.cxbr.rules import RuleBase, parse_rules
from companion.cxbr.sentinel import Sentinel

Behaviour = Callable[..., Context]
"""A context factory: called as ``factory(name=..., sentinels=..., sub_contexts=..., **params)``."""


class Registry(Mapping[str, Behaviour]):
    """The behaviours a mission file may name: ``behaviour name -> Context subclass (or factory)``.

    A read-only mapping, so a binding refines a mission's registry by building a new one:
    ``Registry({**REGISTRY, "transit": ReplanningTransit})``.
    """

    def __init__(self, behaviours: Mapping[str, Behaviour]) -> None:
        self._behaviours = dict(behaviours)

    def __getitem__(self, name: str) -> Behaviour:
        return self._behaviours[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._behaviours)

    def __len__(self) -> int:
        return len(self._behaviours)

    def names(self) -> list[str]:
        """The behaviour names, sorted (for error messages)."""
        return sorted(self._behaviours)


@dataclass(frozen=True)
class ContextSpec:
    """One context as the file describes it."""

    name: str
    behaviour: Behaviour
    params: Mapping[str, Value]
    sentinels: tuple[Sentinel, ...]
    sub_contexts: LevelSpec | None

    def build(self) -> Context:
        sub = self.sub_contexts.build() if self.sub_contexts is not None else None
        return self.behaviour(name=self.name, sentinels=self.sentinels, sub_contexts=sub, **self.params)


@dataclass(frozen=True)
class LevelSpec:
    """One level of contexts as the file describes it."""

    contexts: tuple[ContextSpec, ...]
    transitions: Mapping[str, tuple[str, ...]]
    default: str

    def build(self) -> ContextSet:
        return ContextSet.of([spec.build() for spec in self.contexts], self.transitions, self.default)


@dataclass(frozen=True)
class MissionSpec:
    """A validated mission file; ``build()`` gives one agent its own :class:`Mission`."""

    path: str
    name: str
    description: str
    parameters: Mapping[str, Value]
    facts: Mapping[str, Value]
    rules: str
    objective: Objective
    level: LevelSpec

    def build(self) -> Mission:
        return Mission(self.name, self.level.build(), self.objective, self.facts, self.parameters, self.rules)


def load_mission(path: str | Path, registry: Registry) -> MissionSpec:
    """Read and validate the mission file at ``path``; raises :class:`MissionFileError`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise MissionFileError(str(path), 0, "file", f"cannot read it ({exc.strerror})") from None
    return parse_mission(text, registry, str(path))


def parse_mission(text: str, registry: Registry, path: str = "<string>") -> MissionSpec:
    """Validate mission ``text`` (as if read from ``path``, which errors name)."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else 0
        raise MissionFileError(
            path, line, "file", f"not valid YAML ({getattr(exc, 'problem', exc)})"
        ) from None
    if root is None:
        raise MissionFileError(path, 1, "file", "the file is empty")
    return _Reader(path, registry).mission(root)


_TOP_KEYS = {
    "mission",
    "description",
    "parameters",
    "facts",
    "rules",
    "objective",
    "default",
    "transitions",
    "contexts",
}
_CONTEXT_KEYS = {"behaviour", "params", "sentinels", "sub_contexts"}
_LEVEL_KEYS = {"default", "transitions", "contexts"}


class _Reader:
    """Walks the composed YAML node tree, so that every value keeps its line."""

    def __init__(self, path: str, registry: Registry) -> None:
        self.path = path
        self.registry = registry
        self.parameters: dict[str, Value] = {}
        self.known_facts: set[str] = set()
        self.rules = RuleBase(())
        self._constructor = yaml.SafeLoader("")

    # --- primitives ----------------------------------------------------------------------

    def fail(self, node: yaml.Node, element: str, reason: str) -> MissionFileError:
        return MissionFileError(self.path, node.start_mark.line + 1, element, reason)

    def mapping(self, node: yaml.Node, element: str, allowed: set[str] | None = None) -> dict[str, yaml.Node]:
        if not isinstance(node, yaml.MappingNode):
            raise self.fail(node, element, "expected a mapping (key: value lines)")
        out: dict[str, yaml.Node] = {}
        for key_node, value_node in node.value:
            key = self.value(key_node, element)
            if not isinstance(key, str):
                raise self.fail(key_node, element, f"key {key!r} is not a name")
            if key in out:
                raise self.fail(key_node, f"{element}.{key}", "appears twice")
            if allowed is not None and key not in allowed:
                raise self.fail(
                    key_node,
                    f"{element}.{key}" if element else key,
                    f"unknown key; expected {sorted(allowed)}",
                )
            out[key] = value_node
        return out

    def value(self, node: yaml.Node, element: str) -> object:
        """The plain Python value of a node (lists become tuples, as fact values are)."""
        try:
            value = self._constructor.construct_object(node, deep=True)
        except yaml.YAMLError as exc:
            raise self.fail(node, element, f"bad value ({exc})") from None
        return tuple(value) if isinstance(value, list) else value

    def text(self, node: yaml.Node, element: str) -> str:
        value = self.value(node, element)
        if not isinstance(value, str) or not value.strip():
            raise self.fail(node, element, f"expected a non-empty string, got {value!r}")
        return value

    def name(self, node: yaml.Node, element: str) -> str:
        value = self.text(node, element)
        if not FACT_NAME.match(value):
            raise self.fail(node, element, f"{value!r} is not a name ([A-Za-z_][A-Za-z0-9_]*)")
        return value

    def scalars(self, node: yaml.Node, element: str) -> dict[str, Value]:
        out: dict[str, Value] = {}
        for key, value_node in self.mapping(node, element).items():
            where = f"{element}.{key}"
            if not FACT_NAME.match(key):
                raise self.fail(value_node, where, "not a name ([A-Za-z_][A-Za-z0-9_]*)")
            try:
                out[key] = check_value(key, self.value(value_node, where))
            except FactError as exc:
                raise self.fail(value_node, where, str(exc)) from None
        return out

    def expression(self, name: str, node: yaml.Node, element: str) -> Sentinel:
        if isinstance(node, yaml.MappingNode):
            fields = self.mapping(node, element, {"inferred"})
            if "inferred" not in fields:
                raise self.fail(node, element, "expected an expression or {inferred: FACT}")
            fact = self.name(fields["inferred"], f"{element}.inferred")
            if fact not in self.rules.concludes:
                raise self.fail(
                    fields["inferred"], f"{element}.inferred", f"no rule in 'rules' concludes {fact!r}"
                )
            return Sentinel.inferred(name, fact)
        text = self.text(node, element)
        try:
            return Sentinel.expression(name, text, self.parameters, self.known_facts)
        except CxbrError as exc:
            raise self.fail(node, element, str(exc)) from None

    # --- sections ------------------------------------------------------------------------

    def mission(self, root: yaml.Node) -> MissionSpec:
        top = self.mapping(root, "", _TOP_KEYS)
        for required in ("mission", "objective", "default", "contexts"):
            if required not in top:
                raise self.fail(root, required, "missing")
        name = self.text(top["mission"], "mission")
        description = self.text(top["description"], "description") if "description" in top else ""
        if "parameters" in top:
            self.parameters = self.scalars(top["parameters"], "parameters")
        facts: dict[str, Value] = {}
        if "facts" in top:
            facts = self.scalars(top["facts"], "facts")
            for fact, value_node in self.mapping(top["facts"], "facts").items():
                if fact in RESERVED_FACTS:
                    raise self.fail(value_node, f"facts.{fact}", "reserved for the agent")
        rules_text = self.rules_section(top["rules"]) if "rules" in top else ""
        self.known_facts = set(facts) | set(RESERVED_FACTS) | set(self.rules.concludes)
        objective = self.objective(top["objective"])
        level = self.level(top, root, "")
        return MissionSpec(self.path, name, description, self.parameters, facts, rules_text, objective, level)

    def rules_section(self, node: yaml.Node) -> str:
        text = self.text(node, "rules")
        try:
            self.rules = parse_rules(text)
        except RuleSyntaxError as exc:
            line = node.start_mark.line + 1 + (1 if node.style in ("|", ">") else 0)
            if exc.position is not None:
                line += text[: exc.position].count("\n")
            element = f"rules.{exc.rule}" if exc.rule else "rules"
            raise MissionFileError(self.path, line, element, str(exc)) from None
        return text

    def objective(self, node: yaml.Node) -> Objective:
        fields = self.mapping(node, "objective", {"done", "failed"})
        if "done" not in fields:
            raise self.fail(node, "objective.done", "missing")
        done = self.expression("done", fields["done"], "objective.done")
        failed = (
            self.expression("failed", fields["failed"], "objective.failed") if "failed" in fields else None
        )
        return Objective(done, failed)

    def level(self, fields: Mapping[str, yaml.Node], node: yaml.Node, element: str) -> LevelSpec:
        prefix = f"{element}." if element else ""
        if "contexts" not in fields:
            raise self.fail(node, f"{prefix}contexts", "missing")
        contexts = self.mapping(fields["contexts"], f"{prefix}contexts")
        if not contexts:
            raise self.fail(fields["contexts"], f"{prefix}contexts", "needs at least one context")
        specs = tuple(self.context(n, v, f"{prefix}contexts.{n}") for n, v in contexts.items())
        default = self.name(fields["default"], f"{prefix}default") if "default" in fields else specs[0].name
        if default not in contexts:
            raise self.fail(fields["default"], f"{prefix}default", f"unknown context {default!r}")
        transitions: dict[str, tuple[str, ...]] = {}
        table = self.mapping(fields["transitions"], f"{prefix}transitions") if "transitions" in fields else {}
        for source, targets_node in table.items():
            where = f"{prefix}transitions.{source}"
            if source not in contexts:
                raise self.fail(targets_node, where, f"unknown context {source!r}")
            if not isinstance(targets_node, yaml.SequenceNode):
                raise self.fail(targets_node, where, "expected a list of context names")
            targets = []
            for index, target_node in enumerate(targets_node.value):
                target = self.name(target_node, f"{where}[{index}]")
                if target not in contexts:
                    raise self.fail(target_node, f"{where}[{index}]", f"unknown context {target!r}")
                if target == source or target in targets:
                    raise self.fail(target_node, f"{where}[{index}]", f"{target!r} cannot be listed here")
                targets.append(target)
            transitions[source] = tuple(targets)
        return LevelSpec(specs, transitions, default)

    def context(self, name: str, node: yaml.Node, element: str) -> ContextSpec:
        if not FACT_NAME.match(name):
            raise self.fail(node, element, "a context name must be an identifier")
        fields = self.mapping(node, element, _CONTEXT_KEYS)
        if "behaviour" not in fields:
            raise self.fail(node, f"{element}.behaviour", "missing")
        behaviour_name = self.text(fields["behaviour"], f"{element}.behaviour")
        if behaviour_name not in self.registry:
            raise self.fail(
                fields["behaviour"],
                f"{element}.behaviour",
                f"unknown behaviour {behaviour_name!r}; the registry has {self.registry.names()}",
            )
        behaviour = self.registry[behaviour_name]
        params = self.params(fields["params"], f"{element}.params") if "params" in fields else {}
        sentinels = tuple(
            self.expression(sentinel, sentinel_node, f"{element}.sentinels.{sentinel}")
            for sentinel, sentinel_node in (
                self.mapping(fields["sentinels"], f"{element}.sentinels").items()
                if "sentinels" in fields
                else ()
            )
        )
        sub = None
        if "sub_contexts" in fields:
            sub_fields = self.mapping(fields["sub_contexts"], f"{element}.sub_contexts", _LEVEL_KEYS)
            sub = self.level(sub_fields, fields["sub_contexts"], f"{element}.sub_contexts")
        try:
            inspect.signature(behaviour).bind(name=name, sentinels=sentinels, sub_contexts=sub, **params)
        except TypeError as exc:
            where = fields.get("params", fields["behaviour"])
            raise self.fail(where, f"{element}.params", f"{behaviour_name}: {exc}") from None
        return ContextSpec(name, behaviour, params, sentinels, sub)

    def params(self, node: yaml.Node, element: str) -> dict[str, Value]:
        out: dict[str, Value] = {}
        for key, value_node in self.mapping(node, element).items():
            value = self.value(value_node, f"{element}.{key}")
            if isinstance(value, str) and value.startswith("$"):
                if value[1:] not in self.parameters:
                    raise self.fail(value_node, f"{element}.{key}", f"unknown parameter {value[1:]!r}")
                value = self.parameters[value[1:]]
            try:
                out[key] = check_value(key, value)
            except FactError as exc:
                raise self.fail(value_node, f"{element}.{key}", str(exc)) from None
        return out
