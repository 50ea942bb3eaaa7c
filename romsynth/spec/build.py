"""From problem-file bytes to a validated :class:`~romsynth.spec.problem.Problem`.

Three passes, each refusing bad input with a :class:`~romsynth.core.errors.ProblemError`
that names the file, the field path (``safety.constraints[0].h``), the line and what
was expected:

1. :mod:`romsynth.spec.yamlsafe` reads the YAML strictly (all scalars as text);
2. :mod:`romsynth.spec.schema` checks the structure (unknown keys, required fields);
3. this module parses every expression with :mod:`romsynth.spec.expressions`, checks
   names, shapes, constants and which symbols each field may depend on.
"""

from __future__ import annotations

import hashlib
import typing
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path as FsPath

import pydantic
import sympy as sp

from romsynth.core.errors import ExpressionError, ProblemError
from romsynth.spec import schema as S
from romsynth.spec.expressions import (
    NONSMOOTH_FUNCTIONS,
    Budget,
    Value,
    check_identifier,
    is_matrix,
    parse_expression,
)
from romsynth.spec.problem import (
    CertificateSpec,
    Combination,
    Constraint,
    ErrorCoordinate,
    FilterChoice,
    FullOrderModel,
    InterfaceSpec,
    Problem,
    ProblemSource,
    ReducedOrderModel,
    SafetySpec,
    StartSpec,
    SynthesisRequest,
    WorkspaceBox,
)
from romsynth.spec.yamlsafe import LoadedYaml, format_path, load_yaml_text

__all__ = ["load_problem", "load_problem_text"]

FieldPath = tuple[str | int, ...]


def load_problem(path: str | FsPath) -> Problem:
    """Read, parse and validate a problem file.

    Raises
    ------
    ProblemError
        For a file that cannot be read or any invalid content (exit code 2).
    """
    from romsynth.spec.reading import read_problem_file

    file = str(path)
    raw = read_problem_file(path)  # a regular file of at most MAX_FILE_BYTES, never blocking
    return load_problem_bytes(raw, file)


def load_problem_bytes(raw: bytes, file: str) -> Problem:
    """Validate problem-file bytes; ``file`` names them in messages."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ProblemError(f"not UTF-8 text (byte {exc.start})", "", file) from None
    source = ProblemSource(file, hashlib.sha256(raw).hexdigest(), len(raw))
    return load_problem_text(text, file, source)


def load_problem_text(text: str, file: str, source: ProblemSource | None = None) -> Problem:
    """Validate problem-file text (see :func:`load_problem`)."""
    if source is None:
        raw = text.encode("utf-8")
        source = ProblemSource(file, hashlib.sha256(raw).hexdigest(), len(raw))
    loaded = load_yaml_text(text, file)
    if not isinstance(loaded.data, dict):
        raise ProblemError("expected a mapping of problem fields at the top level", "", file, 1)
    _refuse_planned_route(loaded, file)
    _check_keys(loaded.data, S.ProblemFile, (), loaded, file)
    try:
        spec = S.ProblemFile.model_validate(loaded.data)
    except pydantic.ValidationError as exc:
        raise _convert_validation_error(exc, loaded, file) from None
    problem = _Builder(spec, loaded, file, source).build()
    _refuse_non_doubles(problem, loaded, file)
    from romsynth.spec.domain import check_domains

    check_domains(problem, loaded, file)  # complex values and zero denominators
    return problem


def _refuse_planned_route(loaded: LoadedYaml, file: str) -> None:
    """``certificate.route`` (or an options block) naming a route not implemented yet.

    Refused before the schema check, so the message says what the route is and which
    routes are implemented rather than only that the value is not one of them.
    """
    section = loaded.data.get("certificate")
    if not isinstance(section, dict):
        return
    route = section.get("route")
    route = route.strip() if isinstance(route, str) else None
    what = "route"
    if route not in S.PLANNED_ROUTES:
        route = next((r for r in S.PLANNED_ROUTES if r in section), None)
        what = "an options block for route"
    if route is None:
        return
    path: FieldPath = ("certificate", "route" if what == "route" else route)
    raise ProblemError(
        f"{what} '{route}' ({S.PLANNED_ROUTES[route]}): not implemented yet; the "
        f"implemented routes are {', '.join(S.ROUTES)}",
        format_path(path),
        file,
        loaded.line_of(path),
    )


def _refuse_non_doubles(problem: Problem, loaded, file: str) -> None:
    """A number with no finite real double value: exit 2 with file, line and field."""
    from romsynth.spec.doubles import unrepresentable

    bad = unrepresentable(problem)
    if bad is None:
        return
    field, expr, why = bad
    text = str(expr)
    text = text if len(text) <= 60 else text[:57] + "..."
    hint = (
        "the model must be real"
        if "real" in why
        else "every computation after loading is in double precision; rescale the "
        "problem (other units) or simplify the expression"
    )
    raise ProblemError(
        f"the number {text} {why}: {hint}", format_path(field), file, loaded.line_of(field)
    )


# --------------------------------------------------------------------------- structure
def _model_in(annotation: object) -> type[pydantic.BaseModel] | None:
    """The pydantic model class inside an annotation (``X | None``, ``list[X]``), if any."""
    if isinstance(annotation, type) and issubclass(annotation, pydantic.BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _check_keys(
    data: object, model: type[pydantic.BaseModel], path: FieldPath, loaded: LoadedYaml, file: str
) -> None:
    """Refuse unknown keys, naming the allowed ones (before pydantic's terser message)."""
    if not isinstance(data, dict):
        return
    fields = model.model_fields
    for key, value in data.items():
        if key not in fields:
            allowed = ", ".join(fields)
            raise ProblemError(
                f"unknown key '{key}' (allowed here: {allowed})",
                format_path(path + (key,)),
                file,
                loaded.line_of(path + (key,)),
            )
        inner = _model_in(fields[key].annotation)
        if inner is None:
            continue
        if isinstance(value, list):
            for i, item in enumerate(value):
                _check_keys(item, inner, path + (key, i), loaded, file)
        else:
            _check_keys(value, inner, path + (key,), loaded, file)


_TYPE_MESSAGES = {
    "missing": "required field is missing",
    "string_type": "expected a single value (a number, name or expression), not a list or mapping",
    "list_type": "expected a list",
    "dict_type": "expected a mapping of fields",
    "model_type": "expected a mapping of fields",
    "model_attributes_type": "expected a mapping of fields",
    "int_parsing": "expected an integer",
    "int_type": "expected an integer",
}


def _data_path(loc: Sequence[object], data: object) -> FieldPath:
    """Keep only the parts of a pydantic location that index into the data."""
    out: list[str | int] = []
    node = data
    for part in loc:
        if (
            isinstance(node, dict)
            and isinstance(part, str)
            and part in node
            or isinstance(node, list)
            and isinstance(part, int)
            and 0 <= part < len(node)
        ):
            out.append(part)
            node = node[part]
        elif isinstance(node, dict) and isinstance(part, str) and not _is_type_tag(part):
            out.append(part)  # a missing field
            node = None
    return tuple(out)


def _is_type_tag(part: str) -> bool:
    return any(ch in part for ch in "[]-(") or part in ("str", "int", "list", "dict")


def _convert_validation_error(
    exc: pydantic.ValidationError, loaded: LoadedYaml, file: str
) -> ProblemError:
    errors = exc.errors()
    first = errors[0]
    path = _data_path(first["loc"], loaded.data)
    same = [e for e in errors if _data_path(e["loc"], loaded.data) == path]
    kind = first["type"]
    if len(same) > 1 and kind in ("string_type", "list_type"):
        message = "expected an expression, or a list of expressions (a vector; rows for a matrix)"
    elif kind in _TYPE_MESSAGES:
        message = _TYPE_MESSAGES[kind]
    else:
        message = first["msg"].replace("Input should be", "expected").replace("String", "value")
    return ProblemError(message, format_path(path), file, loaded.line_of(path))


# ---------------------------------------------------------------------------- content
class _Builder:
    """Parses expressions and checks names, shapes and dependencies, field by field."""

    def __init__(
        self, spec: S.ProblemFile, loaded: LoadedYaml, file: str, source: ProblemSource
    ) -> None:
        self.spec = spec
        self.loaded = loaded
        self.file = file
        self.source = source
        self.names: dict[str, Value] = {}
        self.declared_at: dict[str, str] = {}
        self.budget = Budget()  # sizes, degrees and inverses, shared by the whole file

    # -- errors and parsing ------------------------------------------------------------
    def fail(self, path: FieldPath, message: str) -> ProblemError:
        return ProblemError(message, format_path(path), self.file, self.loaded.line_of(path))

    def parse(self, text: str, path: FieldPath, names: Mapping[str, Value] | None = None) -> Value:
        try:
            return parse_expression(text, self.names if names is None else names, self.budget)
        except ExpressionError as exc:
            raise self.fail(path, str(exc)) from None

    def scalar(
        self, text: str, path: FieldPath, allowed: Iterable[sp.Symbol], what: str
    ) -> sp.Expr:
        value = self.parse(text, path)
        if is_matrix(value):
            raise self.fail(
                path, f"expected a scalar, got a {value.shape[0]}x{value.shape[1]} matrix"
            )
        self.check_depends(value, allowed, path, what)
        return value

    def check_depends(
        self, value: Value, allowed: Iterable[sp.Symbol], path: FieldPath, what: str
    ) -> None:
        allowed = set(allowed)
        extra = sorted(str(s) for s in value.free_symbols - allowed)
        if extra:
            names = ", ".join(sorted(str(s) for s in allowed)) or "constants only"
            raise self.fail(
                path,
                f"{what} may depend only on ({names}), but depends on {', '.join(extra)}",
            )

    def constant(self, text: str, path: FieldPath, *, positive: bool = False) -> sp.Expr:
        value = self.scalar(text, path, (), "this value")
        try:
            number = float(value.evalf(30))
        except (TypeError, ValueError, ArithmeticError, RecursionError):
            raise self.fail(path, f"expected a real number, got {value}") from None
        if number != number or number in (float("inf"), float("-inf")):
            raise self.fail(path, f"expected a finite number, got {value}")
        if positive and not number > 0:
            raise self.fail(path, f"expected a positive number, got {value}")
        return value

    def check_size(self, value: Value, path: FieldPath) -> Value:
        """A vector or matrix given entry by entry is within the limits as a whole."""
        try:
            return self.budget.check(value)
        except ExpressionError as exc:
            raise self.fail(path, str(exc)) from None

    def vector(
        self,
        raw: object,
        path: FieldPath,
        length: int,
        allowed: Iterable[sp.Symbol],
        what: str,
    ) -> sp.ImmutableMatrix:
        allowed = tuple(allowed)
        if isinstance(raw, list):
            entries = [self.scalar(t, path + (i,), allowed, what) for i, t in enumerate(raw)]
            value = sp.ImmutableMatrix(entries) if entries else None
        else:
            parsed = self.parse(raw, path)
            value = parsed if is_matrix(parsed) else sp.ImmutableMatrix([parsed])
            self.check_depends(value, allowed, path, what)
        if value is None or value.shape != (length, 1):
            got = "nothing" if value is None else _shape_text(value)
            raise self.fail(path, f"expected a vector of length {length}, got {got}")
        return self.check_size(value, path)

    def matrix(
        self,
        raw: object,
        path: FieldPath,
        shape: tuple[int, int],
        allowed: Iterable[sp.Symbol],
        what: str,
    ) -> sp.ImmutableMatrix:
        allowed = tuple(allowed)
        if isinstance(raw, list):
            rows = []
            for i, row in enumerate(raw):
                rows.append(
                    [self.scalar(t, path + (i, j), allowed, what) for j, t in enumerate(row)]
                )
            if any(len(r) != len(rows[0]) for r in rows):
                raise self.fail(path, "matrix rows have different lengths")
            value = sp.ImmutableMatrix(rows)
        else:
            value = self.parse(raw, path)
            if not is_matrix(value):
                value = sp.ImmutableMatrix([[value]])
            self.check_depends(value, allowed, path, what)
        if value.shape != shape:
            raise self.fail(
                path,
                f"expected a {shape[0]}x{shape[1]} matrix (a list of {shape[0]} rows of "
                f"{shape[1]}), got {_shape_text(value)}",
            )
        return self.check_size(value, path)

    # -- names ---------------------------------------------------------------------------
    def declare(self, name: str, path: FieldPath, value: Value) -> None:
        try:
            check_identifier(name)
        except ExpressionError as exc:
            raise self.fail(path, str(exc)) from None
        if name in self.declared_at:
            raise self.fail(path, f"name '{name}' is already declared at {self.declared_at[name]}")
        self.declared_at[name] = format_path(path)
        self.names[name] = value

    def symbols(self, names: Sequence[str], path: FieldPath) -> tuple[sp.Symbol, ...]:
        out = []
        for i, name in enumerate(names):
            symbol = sp.Symbol(name, real=True)
            self.declare(name, path + (i,), symbol)
            out.append(symbol)
        return tuple(out)

    # -- sections --------------------------------------------------------------------------
    def build(self) -> Problem:
        spec = self.spec
        parameters = self.build_parameters()
        x = self.symbols(spec.fom.states, ("fom", "states"))
        u = self.symbols(spec.fom.inputs, ("fom", "inputs"))
        y = self.symbols(spec.rom.states, ("rom", "states"))
        v = self.symbols(spec.rom.inputs, ("rom", "inputs"))
        r = self.symbols(spec.interface.reference, ("interface", "reference"))
        r_ff = (
            self.symbols(spec.interface.feedforward, ("interface", "feedforward"))
            if spec.interface.feedforward is not None
            else None
        )
        z_names = spec.certificate.error_coordinates or []
        z = tuple(
            self.symbols([e.name], ("certificate", "error_coordinates", i, "name"))[0]
            for i, e in enumerate(z_names)
        )
        # v and z are names only: expressions use psi(x) and T(x, r, r_ff) directly
        for name in [s.name for s in v + z]:
            self.names.pop(name)
        self.build_definitions()
        fom = self.build_fom(x, u)
        rom = self.build_rom(x, y, v)
        safety = self.build_safety(y, len(v))
        interface = self.build_interface(x, u, r, r_ff, len(v))
        start = self.build_start(len(x), len(y))
        certificate = self.build_certificate(x, y, r, r_ff or (), z)
        units = self.build_units(x, y)
        return Problem(
            name=spec.name,
            description=spec.description,
            source=self.source,
            parameters=parameters,
            fom=fom,
            rom=rom,
            safety=safety,
            interface=interface,
            start=start,
            certificate=certificate,
            units=units,
        )

    def build_parameters(self) -> tuple[tuple[str, sp.Expr], ...]:
        out = []
        for name, text in self.spec.parameters.items():
            path = ("parameters", name)
            value = self.constant(text, path)
            self.declare(name, path, value)
            out.append((name, value))
        return tuple(out)

    def build_definitions(self) -> None:
        for name, raw in self.spec.definitions.items():
            path = ("definitions", name)
            self.budget.inverse_depth = 0  # the symbolic inverses nested in this definition
            if isinstance(raw, str):
                value = self.parse(raw, path)
            elif raw and all(isinstance(row, list) for row in raw):
                value = self.matrix(raw, path, (len(raw), len(raw[0])), self.all_symbols(), name)
            elif all(isinstance(t, str) for t in raw) and raw:
                value = self.vector(raw, path, len(raw), self.all_symbols(), name)
            else:
                raise self.fail(path, "expected an expression, a list (vector) or list of rows")
            self.check_size(value, path)
            self.declare(name, path, value)
            self.budget.name_inverse_depth[name] = self.budget.inverse_depth

    def all_symbols(self) -> tuple[sp.Symbol, ...]:
        return tuple(v for v in self.names.values() if isinstance(v, sp.Symbol))

    def build_fom(self, x: tuple, u: tuple) -> FullOrderModel:
        dynamics = self.vector(
            self.spec.fom.dynamics, ("fom", "dynamics"), len(x), x + u, "F(x, u)"
        )
        return FullOrderModel(x, u, dynamics)

    def build_rom(self, x: tuple, y: tuple, v: tuple) -> ReducedOrderModel:
        rom = self.spec.rom
        n, m = len(y), len(v)
        if n > len(x):
            raise self.fail(
                ("rom", "states"), f"the ROM has {n} states, more than the FOM's {len(x)}"
            )
        pi = self.vector(rom.state_projection, ("rom", "state_projection"), n, x, "pi(x)")
        psi = self.vector(rom.control_projection, ("rom", "control_projection"), m, x, "psi(x)")
        f = self.vector(rom.drift, ("rom", "drift"), n, y, "f(y)")
        g = self.matrix(rom.actuation, ("rom", "actuation"), (n, m), y, "g(y)")
        return ReducedOrderModel(y, v, pi, psi, f, g)

    def build_safety(self, y: tuple, m: int) -> SafetySpec:
        safety = self.spec.safety
        constraints = []
        for i, entry in enumerate(safety.constraints):
            path = ("safety", "constraints", i, "h")
            h = self.scalar(entry.h, path, y, "h(y)")
            self.check_smooth(h, path, "h")
            if not h.free_symbols:
                raise self.fail(path, "the constraint does not depend on the ROM state y")
            constraints.append(Constraint(check_name(self, entry.name, path[:-1]), h))
        names = [c.name for c in constraints]
        if len(set(names)) != len(names):
            raise self.fail(("safety", "constraints"), "constraint names must be distinct")
        combination = self.build_combination(len(constraints))
        desired = self.vector(safety.desired, ("safety", "desired"), m, y, "kappa_d(y)")
        self.check_smooth(desired, ("safety", "desired"), "kappa_d")
        return SafetySpec(
            constraints=tuple(constraints),
            combination=combination,
            desired=desired,
            filter=self.build_filter(),
            alpha=self.constant(safety.alpha, ("safety", "alpha"), positive=True),
            epsilon=self.constant(safety.epsilon, ("safety", "epsilon"), positive=True),
            sigma=(
                None
                if safety.sigma is None
                else self.constant(safety.sigma, ("safety", "sigma"), positive=True)
            ),
        )

    def check_smooth(self, value: Value, path: FieldPath, what: str) -> None:
        if value.has(*NONSMOOTH_FUNCTIONS):
            raise self.fail(
                path,
                f"{what} must be smooth: Abs, Max and Min are not allowed here "
                "(combine constraints with 'combine: log_sum_exp' instead of Min)",
            )

    def build_combination(self, count: int) -> Combination:
        combine = self.spec.safety.combine
        if combine is None:
            if count > 1:
                raise self.fail(
                    ("safety", "combine"),
                    f"{count} constraints need a combination, e.g. "
                    "'combine: {method: log_sum_exp, sharpness: 8}'",
                )
            return Combination("single", None)
        k = self.constant(combine.sharpness, ("safety", "combine", "sharpness"), positive=True)
        return Combination(combine.method, k)

    def build_filter(self) -> FilterChoice:
        section = self.spec.safety.filter
        path = ("safety", "filter", "tau")
        if section.kind == "qp":
            if section.tau is not None:
                raise self.fail(path, "the qp filter has no smoothing parameter: remove tau")
            return FilterChoice("qp", None)
        if section.tau is None:
            raise self.fail(
                path, f"the {section.kind} filter needs its smoothing parameter tau > 0"
            )
        return FilterChoice(section.kind, self.constant(section.tau, path, positive=True))

    def build_interface(
        self, x: tuple, u: tuple, r: tuple, r_ff: tuple | None, m: int
    ) -> InterfaceSpec:
        section = self.spec.interface
        if len(r) != m:
            raise self.fail(
                ("interface", "reference"), f"expected {m} names (one per ROM input), got {len(r)}"
            )
        if r_ff is not None and len(r_ff) != m:
            raise self.fail(
                ("interface", "feedforward"),
                f"expected {m} names (one per ROM input), got {len(r_ff)}",
            )
        given = [
            k for k in ("control", "black_box", "synthesize") if getattr(section, k) is not None
        ]
        if len(given) != 1:
            raise self.fail(
                ("interface",),
                "declare exactly one of 'control' (expressions), 'black_box' (a Python "
                "callable named on the command line) or 'synthesize' (romsynth builds it)"
                + (f"; got {', '.join(given)}" if given else ""),
            )
        period = None
        if section.sample_time is not None:
            period = self.constant(section.sample_time, ("interface", "sample_time"), positive=True)
        if section.black_box is not None:
            return InterfaceSpec(
                r, r_ff, None, True, section.black_box.description, sample_time=period
            )
        if section.synthesize is not None:
            synthesis = self.build_synthesis(len(u), len(r))
            return InterfaceSpec(r, r_ff, None, False, "", synthesis, period)
        allowed = x + r + (r_ff or ())
        control = self.vector(
            section.control, ("interface", "control"), len(u), allowed, "k(x, r, r_ff)"
        )
        return InterfaceSpec(r, r_ff, control, False, sample_time=period)

    def build_synthesis(self, inputs: int, m: int) -> SynthesisRequest:
        section = self.spec.interface.synthesize
        path = ("interface", "synthesize")

        def square(raw: object, key: str, size: int) -> sp.ImmutableMatrix | None:
            if raw is None:
                return None
            if isinstance(raw, str):
                value = self.constant(raw, path + (key,), positive=True)
                return sp.ImmutableMatrix(sp.eye(size) * value)
            return self.matrix(raw, path + (key,), (size, size), (), key)

        gain = None
        if section.gain is not None:
            gain = square(section.gain, "gain", m)
        if section.method == "feedback_linearization" and gain is None:
            raise self.fail(
                path + ("gain",), "feedback_linearization needs gain K (scalar or m x m)"
            )
        if section.method == "lmi" and section.max_effort is None:
            raise self.fail(
                path + ("max_effort",),
                "the lmi method needs max_effort: without an effort bound the decay rate is "
                "unbounded",
            )
        return SynthesisRequest(
            method=section.method,
            gain=gain,
            state_weight=self.weight(section.state_weight, path + ("state_weight",)),
            input_weight=square(section.input_weight, "input_weight", inputs),
            max_effort=None
            if section.max_effort is None
            else self.constant(section.max_effort, path + ("max_effort",), positive=True),
            decay=None
            if section.decay is None
            else self.constant(section.decay, path + ("decay",), positive=True),
        )

    def weight(self, raw: object, path: FieldPath) -> sp.ImmutableMatrix | None:
        """A positive scalar (a 1x1 matrix: a multiple of I) or a square matrix of constants."""
        if raw is None:
            return None
        if isinstance(raw, str):
            return sp.ImmutableMatrix([[self.constant(raw, path, positive=True)]])
        size = len(raw)
        return self.matrix(raw, path, (size, size), (), "a weight")

    def build_start(self, n: int, rom_n: int) -> StartSpec:
        start = self.spec.start
        if (start.point is None) == (start.box is None):
            raise self.fail(("start",), "declare exactly one of 'point' or 'box'")
        goal, tolerance = self.build_goal(rom_n)
        horizon = None
        if start.horizon is not None:  # the nominal run: from the point or the box's centre
            horizon = self.constant(start.horizon, ("start", "horizon"), positive=True)
        if start.point is not None:
            if len(start.point) != n:
                raise self.fail(
                    ("start", "point"),
                    f"expected {n} values (the FOM state), got {len(start.point)}",
                )
            point = tuple(
                self.constant(t, ("start", "point", i)) for i, t in enumerate(start.point)
            )
            return StartSpec(point, None, goal, tolerance, horizon)
        if len(start.box) != n:
            raise self.fail(
                ("start", "box"), f"expected {n} intervals (the FOM state), got {len(start.box)}"
            )
        box = tuple(  # irrational ends rounded outward: the box proved contains the declared
            (rounded(lo, "down"), rounded(hi, "up"))
            for lo, hi in (
                self.interval(pair, ("start", "box", i), strict=False)
                for i, pair in enumerate(start.box)
            )
        )
        return StartSpec(None, box, goal, tolerance, horizon)

    def build_goal(self, rom_n: int) -> tuple[tuple[sp.Expr, ...] | None, sp.Expr | None]:
        """start.goal (a ROM point, one constant per ROM state) and its tolerance."""
        start = self.spec.start
        tolerance = None
        if start.goal_tolerance is not None:
            if start.goal is None:
                raise self.fail(("start", "goal_tolerance"), "given without 'goal'")
            tolerance = self.constant(
                start.goal_tolerance, ("start", "goal_tolerance"), positive=True
            )
        if start.goal is None:
            return None, None
        if len(start.goal) != rom_n:
            raise self.fail(
                ("start", "goal"),
                f"expected {rom_n} values (a point of the ROM state y), got {len(start.goal)}",
            )
        goal = tuple(self.constant(t, ("start", "goal", i)) for i, t in enumerate(start.goal))
        return goal, tolerance

    def build_units(self, x: tuple, y: tuple) -> tuple[tuple[str, str], ...]:
        """units: the time 't' or a FOM/ROM state name -> a short unit text."""
        known = ["t"] + [s.name for s in x + y]
        for name in self.spec.units:
            if name not in known:
                raise self.fail(
                    ("units", name), f"expected 't' or a state name ({', '.join(known)})"
                )
        return tuple(self.spec.units.items())

    def interval(
        self, pair: Sequence[str], path: FieldPath, strict: bool
    ) -> tuple[sp.Expr, sp.Expr]:
        lo = self.constant(pair[0], path + (0,))
        hi = self.constant(pair[1], path + (1,))
        bad = (lo >= hi) if strict else (lo > hi)
        if bool(bad):
            raise self.fail(
                path,
                f"lower bound {lo} must be {'below' if strict else 'at most'} upper bound {hi}",
            )
        return lo, hi

    def build_certificate(
        self, x: tuple, y: tuple, r: tuple, r_ff: tuple, z: tuple
    ) -> CertificateSpec:
        section = self.spec.certificate
        w_bound = None
        if section.disturbance_bound is not None:
            w_bound = rounded(  # irrational: rounded down, the box lies inside the declared
                self.constant(
                    section.disturbance_bound, ("certificate", "disturbance_bound"), positive=True
                ),
                "down",
            )
        return CertificateSpec(
            section.route,
            self.build_workspace(y),
            self.build_coordinates(x, r, r_ff, z),
            self.build_mu(),
            self.route_options(),
            self.build_chart(x),
            w_bound,
        )

    def build_workspace(self, y: tuple) -> WorkspaceBox:
        """certificate.workspace: one interval per ROM state; irrational ends rounded
        outward, so the box every bound is taken over contains the declared Y."""
        section = self.spec.certificate
        path = ("certificate", "workspace")
        names = [s.name for s in y]
        if set(section.workspace) != set(names):
            missing = sorted(set(names) - set(section.workspace))
            extra = sorted(set(section.workspace) - set(names))
            detail = "; ".join(
                part
                for part in (
                    f"missing {', '.join(missing)}" if missing else "",
                    f"not ROM states: {', '.join(extra)}" if extra else "",
                )
                if part
            )
            raise self.fail(
                path, f"expected one interval per ROM state ({', '.join(names)}): {detail}"
            )
        bounds = [self.interval(section.workspace[n], path + (n,), strict=True) for n in names]
        lower = tuple(rounded(b[0], "down") for b in bounds)
        upper = tuple(rounded(b[1], "up") for b in bounds)
        return WorkspaceBox(y, lower, upper)

    def build_coordinates(self, x: tuple, r: tuple, r_ff: tuple, z: tuple):
        """certificate.error_coordinates: T(x, r, r_ff) and the bounds of D (an irrational
        bound rounded down, so D lies inside the declared one)."""
        declared = self.spec.certificate.error_coordinates
        if declared is None:
            return None
        out = []
        for i, e in enumerate(declared):
            path = ("certificate", "error_coordinates", i)
            expr = self.scalar(e.expr, path + ("expr",), x + r + r_ff, "T(x, r, r_ff)")
            bound = self.constant(e.bound, path + ("bound",), positive=True)
            out.append(ErrorCoordinate(z[i], expr, rounded(bound, "down")))
        return tuple(out)

    def build_mu(self) -> sp.Expr | None:
        """certificate.mu: 'auto' (None) or a positive rational."""
        text = self.spec.certificate.mu
        if text.strip() == "auto":
            return None
        mu = self.constant(text, ("certificate", "mu"), positive=True)
        if not mu.is_Rational:
            raise self.fail(
                ("certificate", "mu"),
                f"expected a rational number or 'auto', got {mu}: mu defines the set "
                "W = {h - V/mu + c >= 0} the certificate states, which is kept exact in "
                "rationals; write a decimal (e.g. 1.4142) or use 'auto'",
            )
        return mu

    def build_chart(self, x: tuple) -> tuple[tuple[sp.Symbol, sp.Expr], ...] | None:
        """certificate.chart: states on a manifold, each a function of the remaining states."""
        chart = self.spec.certificate.chart
        if chart is None:
            return None
        by_name = {s.name: s for s in x}
        keys = []
        for name in chart:
            if name not in by_name:
                raise self.fail(
                    ("certificate", "chart", name),
                    f"expected a FOM state ({', '.join(by_name)}), got '{name}'",
                )
            keys.append(by_name[name])
        rest = tuple(s for s in x if s not in keys)
        entries = []
        for key in keys:
            path = ("certificate", "chart", key.name)
            expr = self.scalar(chart[key.name], path, rest, "a function of the other FOM states")
            entries.append((key, expr))
        return tuple(entries)

    def route_options(self) -> tuple[tuple[str, object], ...]:
        section = self.spec.certificate
        for route in S.ROUTES:
            if route != section.route and getattr(section, route) is not None:
                raise self.fail(
                    ("certificate", route),
                    f"options for route '{route}' given, but the route is '{section.route}'",
                )
        options = getattr(section, section.route)
        if options is None:
            options = _DEFAULT_OPTIONS[section.route]()
        return tuple(options.model_dump().items())


def rounded(value: sp.Expr, side: str) -> sp.Expr:
    """A rational in place of an irrational set bound (``sqrt(26)``), on the safe ``side``.

    The workspace Y and the domain D are boxes every bound and check is taken over; an
    irrational end is replaced by the rational end of an interval enclosure of it (accurate
    to 200 bits: "up" or "down", about 1e-60 relative), so Y is rounded outward (it
    contains the declared box) and the coordinate bounds and the disturbance box inward
    (D lies inside the declared one), and every exact stage works on rationals. A
    rational stays as it is.
    """
    if value.is_Rational:
        return value
    from romsynth.bounds.compiler import constant_interval

    lo, hi = constant_interval(value)
    end = hi if side == "up" else lo
    return sp.Rational(end.numerator, end.denominator)


_DEFAULT_OPTIONS: dict[str, Callable[[], pydantic.BaseModel]] = {
    "lmi": S.LmiOptions,
    "local": S.LocalOptions,
    "sos": S.SosOptions,
    "empirical": S.EmpiricalOptions,
}


def check_name(builder: _Builder, name: str, path: FieldPath) -> str:
    try:
        return check_identifier(name)
    except ExpressionError as exc:
        raise builder.fail(path + ("name",), str(exc)) from None


def _shape_text(value: sp.ImmutableMatrix) -> str:
    rows, cols = value.shape
    return f"a vector of length {rows}" if cols == 1 else f"a {rows}x{cols} matrix"
