"""The FMU as a plant model: ``ModelExchangePlant`` gives simparc's integrators the FMU's
derivatives, ``CoSimulationPlant`` steps the FMU with its own solver between I/O instants.

Both are ``simparc.plant_contracts.PlantModel``\\ s with ``STATE`` (the FMU's continuous states,
``x[1]``-style names for array elements), ``INPUTS`` (the names actuators drive, each an FMU
input), ``outputs`` (the recorded FMU variables beside the state) and ``sensor`` (a plant sensor
reading an FMU variable). A co-simulation plant has ``step(t0, t1, s, inputs)`` instead of usable
derivatives: ``kernel.plantrt.PlantRT`` calls it for every segment between I/O instants.

``open_fmu_plant`` checks the ``plant`` section against the model description (every problem a
``ValueError((key...), message)`` located under ``plant``), instantiates and initializes the
FMU: an FMU that does not instantiate or initialize is a located error of ``plant.fmu``. During
a run, an FMI call that fails or a non-finite value is an ``FMUError`` at the virtual time it
happened; the plant then stays where it was.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .description import INTERFACES, REAL_TYPES, Description, Element, read_description
from .errors import FMUError
from .instance import FMIFailure, Instance, real_array, vr_array
from .values import start_values, unit_factor

__all__ = ["FMU_MODEL", "CoSimulationPlant", "FMUPlant", "ModelExchangePlant", "open_fmu_plant"]

#: the ``plant.model`` of an FMU plant (filled in by the configuration when ``plant.fmu`` is given)
FMU_MODEL = "simparc.fmu:FMUPlant"

_READABLE = frozenset({"output", "local", "calculatedParameter"})
_SETTABLE_START = frozenset({"exact", "approx"})

Path_ = tuple[str | int, ...]


@dataclass
class _Plan:
    """What the ``plant`` section asks of the FMU, resolved against its model description."""

    interface: str
    sizes: dict[int, int]
    states: list[tuple[Element, Element]]
    inputs: list[tuple[str, Element]]
    outputs: list[tuple[str, Element]]
    structural: list[tuple[Any, list[Any]]] = field(default_factory=list)
    starts: list[tuple[Any, list[Any]]] = field(default_factory=list)


class _Group:
    """Scalars of several FMU variables read or written by one FMI call: ``vrs`` the variables'
    value references, ``buf`` their values (arrays whole, FMI 3.0), ``index`` each scalar's place."""

    def __init__(self, desc: Description, elements: Sequence[Element], sizes: Mapping[int, int]):
        offsets: dict[int, int] = {}
        vrs: list[int] = []
        total = 0
        for el in elements:
            vr = el.var.valueReference
            if vr not in offsets:
                offsets[vr] = total
                vrs.append(vr)
                total += desc.size(el.var, sizes)
        self.vrs = vr_array(vrs)
        self.nvr = len(vrs)
        self.total = total
        self.buf = real_array(total)
        self.index = [offsets[el.var.valueReference] + el.index for el in elements]


def _fill_starts(group: _Group, desc: Description, elements: Sequence[Element], sizes: Mapping[int, int]) -> None:
    """Fill ``group``'s buffer with the start values of its variables (0 where none is given)."""
    seen: set[int] = set()
    for el, i in zip(elements, group.index):
        vr = el.var.valueReference
        if vr in seen:
            continue
        seen.add(vr)
        start = (el.var.start or "").split()
        base = i - el.index
        for k in range(desc.size(el.var, sizes)):
            try:
                group.buf[base + k] = float(start[k]) if k < len(start) else (float(start[0]) if len(start) == 1 else 0.0)
            except ValueError:
                group.buf[base + k] = 0.0


def _elements(desc: Description, name: Any, sizes: Mapping[int, int], where: Path_) -> list[Element]:
    if not isinstance(name, str) or not name:
        raise ValueError(where, "expected the name of an FMU variable")
    try:
        return desc.lookup(name, sizes)
    except KeyError as exc:
        raise ValueError(where, str(exc.args[0])) from None


def _mapping(spec: Any, key: str) -> list[tuple[str, str, Path_]]:
    """``inputs``/``outputs`` as (name, FMU variable, where): a mapping name -> variable, or a
    list of variables named after themselves."""
    if isinstance(spec, Mapping):
        return [(str(k), v, (key, k)) for k, v in spec.items()]
    return [(v if isinstance(v, str) else "", v, (key, i)) for i, v in enumerate(spec)]


def _causality(var: Any) -> str:
    return f"causality {var.causality}, variability {var.variability}, initial {var.initial}"


def _plan(
    desc: Description,
    interface: str | None,
    inputs: Any,
    outputs: Any,
    parameters: Mapping[str, Any],
    initial: Mapping[str, Any],
) -> _Plan:
    have = desc.interfaces()
    if interface is None:
        interface = have[0]
    elif interface not in INTERFACES:
        raise ValueError(("interface",), f"unknown interface {interface!r}; one of {', '.join(INTERFACES)}")
    elif interface not in have:
        raise ValueError(("interface",), f"{desc.file} has no {interface} interface; it has {', '.join(have)}")
    md = desc.md
    if interface == "model-exchange" and md.numberOfEventIndicators > 0:
        hint = (
            "use interface: co-simulation (the FMU's own solver handles them)"
            if "co-simulation" in have
            else "it has no co-simulation interface"
        )
        raise ValueError(
            ("interface",) if "co-simulation" in have else ("fmu",),
            f"{desc.file} has {md.numberOfEventIndicators} event indicators: model exchange needs event handling, "
            f"which simparc's integrators do not do; {hint}",
        )
    if interface == "co-simulation" and not md.coSimulation.canHandleVariableCommunicationStepSize:
        raise ValueError(
            ("interface",),
            f"{desc.file} cannot handle a variable communication step (canHandleVariableCommunicationStepSize is false), "
            "and simparc steps it from one I/O instant to the next"
            + ("; use interface: model-exchange" if "model-exchange" in have else ""),
        )

    # structural parameters first: they size the arrays
    sizes: dict[int, int] = {}
    structural: list[tuple[Any, list[Any]]] = []
    for key, value in parameters.items():
        var = desc.variables.get(key)
        if var is not None and var.causality == "structuralParameter":
            try:
                values = start_values(value, [Element(var, 0, var.name)], desc)
            except ValueError as exc:
                raise ValueError(("parameters", key), str(exc)) from None
            structural.append((var, values))
            if var.type.startswith(("Int", "UInt")):
                sizes[var.valueReference] = int(values[0])

    states = desc.states(sizes)
    for el, der in states:
        if el.var.type not in REAL_TYPES or der.var.type not in REAL_TYPES:
            raise ValueError(("fmu",), f"{desc.file}: the state {el.name!r} is not a Float64/Real variable")

    plan = _Plan(interface, sizes, states, [], [], structural)
    state_names = {el.name for el, _ in states}

    # inputs: every real input by default
    if inputs is None:
        plan.inputs = [
            (el.name, el)
            for v in md.modelVariables
            if v.causality == "input" and getattr(v, "alias", None) is None and v.type in REAL_TYPES
            for el in desc.elements(v, sizes)
        ]
    else:
        driven: dict[str, str] = {}  # FMU input element -> the plant input that drives it
        for name, ref, where in _mapping(inputs, "inputs"):
            els = _elements(desc, ref, sizes, where)
            var = els[0].var
            if var.causality != "input":
                raise ValueError(where, f"{ref!r} is not an input of the FMU ({_causality(var)}); actuators drive its inputs")
            if var.type not in REAL_TYPES:
                raise ValueError(where, f"{ref!r} is an input of type {var.type}; simparc drives real (Float64) inputs only")
            if len(els) > 1 and isinstance(inputs, Mapping):
                raise ValueError(where, f"{ref!r} is an array of {len(els)}: map its elements ({els[0].name}, ...) one by one")
            for el in els:
                first = driven.setdefault(el.name, name)
                if first != name:
                    raise ValueError(where, f"{el.name!r} is driven by the input {first!r} already: one FMU input takes one plant input")
            plan.inputs.extend((name if len(els) == 1 else el.name, el) for el in els)

    # outputs: every real output by default
    if outputs is None:
        plan.outputs = [
            (el.name, el)
            for v in md.modelVariables
            if v.causality == "output" and getattr(v, "alias", None) is None and v.type in REAL_TYPES
            for el in desc.elements(v, sizes)
        ]
    else:
        for name, ref, where in _mapping(outputs, "outputs"):
            els = _elements(desc, ref, sizes, where)
            var = els[0].var
            if var.causality not in _READABLE:
                hint = " (it is recorded already, as a plant input)" if var.causality == "input" else ""
                raise ValueError(where, f"{ref!r} cannot be an output ({_causality(var)}){hint}; outputs are output or local variables")
            if var.type not in REAL_TYPES:
                raise ValueError(where, f"{ref!r} is of type {var.type}; simparc records real (Float64) variables only")
            if len(els) > 1 and isinstance(outputs, Mapping):
                raise ValueError(where, f"{ref!r} is an array of {len(els)}: map its elements ({els[0].name}, ...) one by one")
            plan.outputs.extend((name if len(els) == 1 else el.name, el) for el in els)

    # recorded names must be distinct
    seen: dict[str, str] = {"t": "the time column"}
    seen.update({n: f"the state {n!r}" for n in state_names})
    for name, _el in plan.inputs:
        where = ("inputs", name) if isinstance(inputs, Mapping) else ("inputs",)
        if name in seen:
            raise ValueError(where, f"the input name {name!r} is taken by {seen[name]}")
        seen[name] = f"the input {name!r}"
    kept = []
    for name, el in plan.outputs:
        where = ("outputs", name) if isinstance(outputs, Mapping) else ("outputs",)
        if name in state_names and el.name == name:
            continue  # a state that is also an output is recorded once
        if name in seen:
            raise ValueError(where, f"the output name {name!r} is taken by {seen[name]}")
        seen[name] = f"the output {name!r}"
        kept.append((name, el))
    plan.outputs = kept

    # parameters and start values
    for key, value in parameters.items():
        where = ("parameters", key)
        var = desc.variables.get(key)
        if var is None:
            _elements(desc, key, sizes, where)  # raises: unknown, or an element of an array
            raise ValueError(where, f"{key!r} is an element: set the whole array {key.partition('[')[0]!r}")
        if var.causality == "structuralParameter":
            continue
        if var.causality != "parameter":
            hint = "; set its start value under initial" if var.causality in ("output", "local") and var.initial in _SETTABLE_START else ""
            raise ValueError(where, f"{key!r} is not a parameter of the FMU ({_causality(var)}){hint}")
        if var.variability == "constant":
            raise ValueError(where, f"{key!r} is a constant")
        try:
            plan.starts.append((var, start_values(value, desc.elements(var, sizes), desc)))
        except ValueError as exc:
            raise ValueError(where, str(exc)) from None
    for key, value in initial.items():
        where = ("initial", key)
        var = desc.variables.get(key)
        if var is None:
            _elements(desc, key, sizes, where)
            raise ValueError(where, f"{key!r} is an element: set the whole array {key.partition('[')[0]!r}")
        if var.causality in ("parameter", "structuralParameter"):
            raise ValueError(where, f"{key!r} is a parameter of the FMU: set it under parameters")
        if var.causality == "input":
            raise ValueError(where, f"{key!r} is an input: actuators drive it (inputs start at 0 until commanded)")
        if var.causality not in ("output", "local") or var.initial not in _SETTABLE_START or var.variability == "constant":
            raise ValueError(where, f"{key!r} has no start value one may set ({_causality(var)})")
        try:
            plan.starts.append((var, start_values(value, desc.elements(var, sizes), desc)))
        except ValueError as exc:
            raise ValueError(where, str(exc)) from None
    return plan


class FMUPlant:
    """A plant model made of an FMU (built by ``open_fmu_plant``; the subclasses are the two
    interfaces). ``STATE`` and ``INPUTS`` are per instance: the FMU's."""

    STATE: Sequence[str] = ()
    INPUTS: Sequence[str] = ()

    def __init__(self, desc: Description, plan: _Plan, max_step: float):
        self.desc = desc
        self.plan = plan
        self.file = desc.file
        self.max_step = max_step
        self.STATE = tuple(el.name for el, _ in plan.states)
        self.INPUTS = tuple(name for name, _ in plan.inputs)
        self.failed = False
        self._inst: Instance | None = None
        self._n = len(plan.states)
        self._t = 0.0  # the FMU's time (s)

    # ------------------------------------------------------------------ building

    @classmethod
    def from_config(cls, params: Mapping[str, Any], initial: Mapping[str, Any], quantity: Any) -> FMUPlant:
        """Not the way to build an FMU plant: ``plant.fmu`` is (see ``open_fmu_plant``)."""
        raise ValueError(("fmu",), "an FMU plant is built from plant.fmu (the FMU file), not from a model class")

    def _start(self) -> None:
        """Instantiate, set parameters and start values, initialize (``FMIFailure`` on failure)."""
        desc, plan = self.desc, self.plan
        inst = Instance(desc, plan.interface, Path(desc.file).stem or "fmu")
        self._inst = inst
        if plan.structural:
            inst.configure(plan.structural)
        for var, values in plan.starts:
            inst.set_values(var, values)
        self._in = _Group(desc, [el for _, el in plan.inputs], plan.sizes)
        self._out = _Group(desc, [el for _, el in plan.outputs], plan.sizes)
        self._st = _Group(desc, [el for el, _ in plan.states], plan.sizes)
        self._bind(inst)
        if self._in.nvr:  # simparc's inputs are 0 until an actuator commands them
            _fill_starts(self._in, desc, [el for _, el in plan.inputs], plan.sizes)
            for i in self._in.index:
                self._in.buf[i] = 0.0
            self._write(self._in)
        self._u = [0.0] * len(self.INPUTS)
        next_event = inst.initialize()
        if next_event is not None and not inst.cs:
            raise FMIFailure(
                "the initialization",
                f"a time event at t = {next_event:g} s",
                "model exchange needs event handling, which simparc's integrators do not do; use interface: co-simulation",
            )
        self._y0 = self._read_states()

    def _bind(self, inst: Instance) -> None:
        """Bind the FMI functions of the hot paths (the FMPy calls that check the status)."""
        fmu, c = inst.fmu, inst.c
        if inst.v3:
            set_real, get_real = fmu.fmi3SetFloat64, fmu.fmi3GetFloat64
            self._write = lambda g: set_real(c, g.vrs, g.nvr, g.buf, g.total)
            self._read = lambda g: get_real(c, g.vrs, g.nvr, g.buf, g.total)
        else:
            set_real2, get_real2 = fmu.fmi2SetReal, fmu.fmi2GetReal
            self._write = lambda g: set_real2(c, g.vrs, g.nvr, g.buf)
            self._read = lambda g: get_real2(c, g.vrs, g.nvr, g.buf)

    def close(self) -> None:
        """Terminate and free the FMU instance (also done when the plant is garbage-collected)."""
        if self._inst is not None:
            self._inst.close()

    # ------------------------------------------------------------------ errors

    def _fault(self, exc: Exception, t: float, where: str = "") -> FMUError:
        """An FMI failure at time ``t`` (s) as the run's ``FMUError``; the plant stops."""
        self.failed = True
        failure = exc if isinstance(exc, FMIFailure) else self._inst.failure(exc)  # type: ignore[union-attr]
        return FMUError(round(t * 1e9), failure.text(where), self.file)

    def _nonfinite(self, t: float, names: Sequence[str], values: Sequence[float], function: str) -> FMUError:
        bad = next(i for i, v in enumerate(values) if not math.isfinite(v))
        self.failed = True
        return FMUError(round(t * 1e9), f"{function} returned OK but {names[bad]} = {values[bad]!r}", self.file)

    # ------------------------------------------------------------------ I/O

    def _read_states(self) -> list[float]:
        if not self._n:
            return []
        self._read(self._st)
        buf = self._st.buf
        return [buf[i] for i in self._st.index]

    def _set_inputs(self, u: Sequence[float]) -> None:
        g = self._in
        for i, v in zip(g.index, u):
            g.buf[i] = v
        self._write(g)
        self._u = list(u)

    def initial_state(self) -> list[float]:
        """The state after the FMU's initialization (its start values and parameters applied)."""
        return list(self._y0)

    def _values(self, s: list[float], t: float) -> None:
        """Bring the FMU's readable variables to the state ``s`` at ``t`` (model exchange);
        nothing for co-simulation, whose FMU holds its own state."""

    def outputs(self, s: list[float]) -> dict[str, float]:
        """The recorded outputs (``plant.outputs``) at the state ``s``."""
        if self.failed or not self.plan.outputs:
            return {}
        try:
            self._values(s, self._t)
            self._read(self._out)
        except Exception as exc:
            raise self._fault(exc, self._t) from None
        buf = self._out.buf
        out = {name: buf[i] for (name, _), i in zip(self.plan.outputs, self._out.index)}
        total = sum(out.values())
        if total - total != 0:
            fn = f"fmi{self.desc.version}Get{'Float64' if self.desc.version == 3 else 'Real'}"
            raise self._nonfinite(self._t, list(out), list(out.values()), fn)
        return out

    def sensor(self, spec: Mapping[str, Any], quantity: Any) -> Callable[[float, list[float], Any], tuple[Any, float]]:
        """A plant sensor reading one FMU variable: ``{kind: variable, variable: name, noise:
        sigma, unit: u}`` (``variable`` an FMU variable, an element ``x[2]``, or a name of
        ``outputs``/``inputs``; an array is read as a list; ``unit`` converts the reading to
        ``u``; ``noise`` is Gaussian, in the reading's unit)."""
        spec = dict(spec)
        if spec.pop("kind", None) != "variable":
            raise ValueError(("kind",), "an FMU plant has one sensor kind: 'variable' (with variable: <FMU variable>)")
        ref = spec.pop("variable", None)
        unit = spec.pop("unit", None)
        noise = spec.pop("noise", 0.0)
        if spec:
            key = next(iter(spec))
            raise ValueError((key,), f"unknown key {key!r}; a variable sensor has variable, unit, noise")
        if ref is None:
            raise ValueError(("variable",), "the FMU variable this sensor reads is missing (variable: <name>)")
        names = dict(self.plan.outputs) | dict(self.plan.inputs)
        if isinstance(ref, str) and ref in names and ref not in self.desc.variables:
            els = [names[ref]]
        else:
            els = _elements(self.desc, ref, self.plan.sizes, ("variable",))
        var = els[0].var
        if var.type not in REAL_TYPES:
            raise ValueError(("variable",), f"{ref!r} is of type {var.type}; sensors read real (Float64) variables")
        if var.causality == "independent":
            raise ValueError(
                ("variable",), f"{ref!r} is the FMU's independent variable (its time): a sensor reads a state, an output or an input"
            )
        if var.causality not in _READABLE | {"input"}:
            raise ValueError(("variable",), f"{ref!r} is not a variable that changes during the run ({_causality(var)})")
        factor, offset = 1.0, 0.0
        if unit is not None:
            if not isinstance(unit, str):
                raise ValueError(("unit",), "expected a unit name, e.g. deg")
            try:
                f, o = unit_factor(unit, var, self.desc)  # fmu = f * reading + o
            except ValueError as exc:
                raise ValueError(("unit",), str(exc)) from None
            factor, offset = 1.0 / f, -o / f
        try:
            sigma = float(quantity(noise, "number"))
        except ValueError as exc:
            raise ValueError(("noise",), str(exc)) from None
        if not sigma >= 0 or not math.isfinite(sigma):
            raise ValueError(("noise",), "must be a finite number >= 0")
        return self._reader(els, factor, offset, sigma)

    def _reader(
        self, els: list[Element], factor: float, offset: float, sigma: float
    ) -> Callable[[float, list[float], Any], tuple[Any, float]]:
        state_index = {el.name: i for i, (el, _) in enumerate(self.plan.states)}
        inputs = {el.name: i for i, (_, el) in enumerate(self.plan.inputs)}
        one = len(els) == 1
        if all(el.name in state_index for el in els):
            idx = [state_index[el.name] for el in els]

            def from_state(t: float, s: list[float], rng: Any) -> tuple[Any, float]:
                vals = [factor * s[i] + offset + (rng.normal(0.0, sigma) if sigma else 0.0) for i in idx]
                return (vals[0] if one else vals), 0.0

            return from_state
        if all(el.name in inputs for el in els):
            iidx = [inputs[el.name] for el in els]

            def from_inputs(t: float, s: list[float], rng: Any) -> tuple[Any, float]:
                vals = [factor * self._u[i] + offset + (rng.normal(0.0, sigma) if sigma else 0.0) for i in iidx]
                return (vals[0] if one else vals), 0.0

            return from_inputs
        group = _Group(self.desc, els, self.plan.sizes)

        def from_fmu(t: float, s: list[float], rng: Any) -> tuple[Any, float]:
            if self.failed:
                return None, 0.0
            try:
                self._values(s, t)
                self._read(group)
            except Exception as exc:
                raise self._fault(exc, t) from None
            buf = group.buf
            vals = [factor * buf[i] + offset + (rng.normal(0.0, sigma) if sigma else 0.0) for i in group.index]
            return (vals[0] if one else vals), 0.0

        return from_fmu

    def derivatives(self, t: float, s: list[float], u: list[float]) -> list[float]:
        """ds/dt (model exchange; see ``ModelExchangePlant``)."""
        raise FMUError(round(t * 1e9), "a co-simulation FMU has no derivatives: it is stepped (plant.integrator does not apply)", self.file)


class ModelExchangePlant(FMUPlant):
    """An FMU for model exchange: ``derivatives(t, s, u)`` sets the time, the state and the
    inputs and returns the FMU's state derivatives; simparc's integrators do the rest."""

    def _bind(self, inst: Instance) -> None:
        super()._bind(inst)
        fmu, c, n = inst.fmu, inst.c, self._n
        x, dx = real_array(n), real_array(n)
        self._x, self._dx = x, dx
        if inst.v3:
            set_time, set_states, get_der = fmu.fmi3SetTime, fmu.fmi3SetContinuousStates, fmu.fmi3GetContinuousStateDerivatives
            completed = fmu.completedIntegratorStep
        else:
            set_time, set_states, get_der = fmu.fmi2SetTime, fmu.fmi2SetContinuousStates, fmu.fmi2GetDerivatives
            completed = fmu.completedIntegratorStep
        self._set_time = lambda t: set_time(c, t)
        self._set_states = (lambda: set_states(c, x, n)) if n else (lambda: None)
        self._get_der = (lambda: get_der(c, dx, n)) if n else (lambda: None)
        self._completed = completed
        self._der_names = tuple(der.name for _, der in self.plan.states)

    def derivatives(self, t: float, s: list[float], u: list[float]) -> list[float]:
        """ds/dt of the FMU at ``t`` for the state ``s`` and the inputs ``u`` held."""
        n = self._n
        if self.failed:
            return [0.0] * n
        try:
            self._set_time(t)
            self._t = t
            if n:
                self._x[:] = s
                self._set_states()
            if u != self._u:
                self._set_inputs(u)
            self._get_der()
        except Exception as exc:
            raise self._fault(exc, t) from None
        d = self._dx[:n]
        total = sum(d)
        if total - total != 0:  # NaN or inf
            fn = "fmi3GetContinuousStateDerivatives" if self._inst.v3 else "fmi2GetDerivatives"  # type: ignore[union-attr]
            raise self._nonfinite(t, self._der_names, d, fn)
        return d

    def _values(self, s: list[float], t: float) -> None:
        # the accepted state of the last step: tell the FMU, which may ask for a step event
        self._set_time(t)
        if self._n:
            self._x[:] = s
            self._set_states()
        enter_event, terminate = self._completed()
        if enter_event or terminate:
            what = "an event" if enter_event else "to terminate"
            raise FMIFailure(
                "fmi2CompletedIntegratorStep" if not self._inst.v3 else "fmi3CompletedIntegratorStep",  # type: ignore[union-attr]
                f"a request for {what}",
                "model exchange with events is not supported; use interface: co-simulation",
            )


class CoSimulationPlant(FMUPlant):
    """An FMU for co-simulation: ``step(t0, t1, s, inputs)`` sets the inputs and calls the
    FMU's ``doStep`` from ``t0`` to ``t1`` (in communication steps no longer than
    ``plant.integrator.step`` when an actuator lag makes the inputs vary), then reads the state."""

    def _bind(self, inst: Instance) -> None:
        super()._bind(inst)
        fmu = inst.fmu
        self._do_step = fmu.doStep
        self._step_fn = "fmi3DoStep" if inst.v3 else "fmi2DoStep"

    def step(self, t0: float, t1: float, s: list[float], inputs: Callable[[float], Sequence[float]]) -> list[float]:
        """The state at ``t1`` after stepping the FMU from ``t0`` with ``inputs(t)`` (the inputs
        at time ``t``): held over the interval when they do not vary, else over communication
        steps no longer than ``max_step``, each holding the inputs at its midpoint (second order
        in the step for a lagged input, where holding its start value is first order)."""
        if self.failed or t1 <= t0:
            return s
        u0 = list(inputs(t0))
        varying = u0 != list(inputs(t1))
        n = max(1, math.ceil((t1 - t0) / self.max_step - 1e-9)) if varying else 1
        t = t0
        for k in range(n):
            tk = t1 if k == n - 1 else t0 + (t1 - t0) * (k + 1) / n
            u = list(inputs(t + (tk - t) / 2)) if varying else u0
            try:
                if u != self._u:
                    self._set_inputs(u)
                result = self._do_step(t, tk - t)
            except Exception as exc:
                raise self._fault(exc, tk, f" from t = {t:.9g} s") from None
            if result and result[1]:  # FMI 3.0: terminateSimulation
                self.failed = True
                raise FMUError(round(tk * 1e9), f"{self._step_fn} asked to terminate the simulation (from t = {t:.9g} s)", self.file)
            t = tk
        self._t = t1
        try:
            y = self._read_states()
        except Exception as exc:
            raise self._fault(exc, t1) from None
        total = sum(y)
        if total - total != 0:
            raise self._nonfinite(t1, self.STATE, y, self._step_fn)
        return y


def open_fmu_plant(
    path: str | Path,
    *,
    interface: str | None = None,
    inputs: Any = None,
    outputs: Any = None,
    parameters: Mapping[str, Any] | None = None,
    initial: Mapping[str, Any] | None = None,
    max_step: float = 0.01,
) -> FMUPlant:
    """The FMU at ``path`` as a plant model, instantiated and initialized at t = 0.

    ``interface`` ``co-simulation`` or ``model-exchange`` (default: co-simulation when the FMU
    has it); ``inputs``/``outputs`` a mapping name -> FMU variable or a list of FMU variables
    (default: all its real inputs / outputs); ``parameters`` and ``initial`` FMU variables ->
    values (parameters; start values of states and outputs); ``max_step`` (s) the longest
    communication step while inputs vary. Problems are ``ValueError((key...), message)`` with
    the key relative to the ``plant`` section."""
    desc = read_description(path)
    plan = _plan(desc, interface, inputs, outputs, dict(parameters or {}), dict(initial or {}))
    desc.check_binary(plan.interface)
    cls = CoSimulationPlant if plan.interface == "co-simulation" else ModelExchangePlant
    plant = cls(desc, plan, max_step)
    try:
        plant._start()
    except FMIFailure as exc:
        plant.close()
        raise ValueError(("fmu",), f"{desc.file}: {exc.text()}") from None
    except Exception as exc:  # FMPy and the FMU's binary can raise anything while loading
        plant.close()
        text = " ".join(str(exc).split())
        raise ValueError(("fmu",), f"{desc.file}: {type(exc).__name__}: {text}") from None
    return plant
