"""The structure of the four low-level loops, declared once.

Each loop regulates a few states of the hover linearisation with one input, in error
coordinates (the position state is ``e = p - p_ref``), optionally with an internal model
of order :data:`INTERNAL_MODEL_ORDER` driven by that error.  Everything that depends on
which states, input, measurements and output a loop has reads :data:`LOOPS`: the
configuration check of the Q lengths, the subsystem cut of the rigid-body model, the loop
design, the report, the C struct layout, the constant titles and the C templates.  The
numpy reference (host_sim/controllers/mil.py) is written independently and only tested against it.

This is structure, not tuning: no configuration value changes it (the structural hash in
the preamble of ``arva_es.h``/``arva_es.c`` covers its sizes).
"""

from __future__ import annotations

from dataclasses import dataclass

#: Order of the internal model ``eta' = Phi(omega) eta + G e`` (poles 0, +-j omega: a biased
#: sinusoid at omega is tracked with zero steady-state error).
INTERNAL_MODEL_ORDER = 3

#: Roles a plant state can have; the cascade bounds the part of the law up to each role
#: (firmware/CONTROLLER.md, "Low-level step").
ROLES = ("position", "velocity", "angle", "rate")


@dataclass(frozen=True)
class PlantState:
    """One plant state of a loop.

    ``name`` is its name in the gain vector and the report, ``model`` the state of the
    12-state rigid-body model (design/rigid_body.py) it is, ``role`` one of :data:`ROLES`
    and ``field``/``axis`` the input-struct word it is measured from (the position state is
    that word minus the reference on the same axis).
    """

    name: str
    model: str
    role: str
    field: str
    axis: int

    @property
    def word(self) -> str:
        """The measured input word, e.g. ``pos_ned_m[1]``."""
        return f"{self.field}[{self.axis}]"


@dataclass(frozen=True)
class LoopStructure:
    """States, input, internal model and output of one low-level loop.

    ``index`` is the loop's place in :data:`LOOP_ORDER` (its saturation word and status
    bit); ``actuator`` is ``"torque"`` (output ``torque_nm[axis]``) or ``"thrust"``
    (``thrust_n``); ``input`` is the rigid-body input it drives.
    """

    name: str
    index: int
    summary: str
    states: tuple[PlantState, ...]
    input: str
    actuator: str
    axis: int
    im_order: int

    def __post_init__(self):
        roles = [s.role for s in self.states]
        if any(r not in ROLES for r in roles) or len(set(roles)) != len(roles):
            raise ValueError(f"loop {self.name}: state roles {roles} must be distinct, from {ROLES}")
        if self.im_order not in (0, INTERNAL_MODEL_ORDER):
            raise ValueError(f"loop {self.name}: internal-model order {self.im_order}")
        if self.im_order and roles[0] != "position":
            raise ValueError(f"loop {self.name}: the internal model needs a position error first")

    @property
    def has_internal_model(self) -> bool:
        return self.im_order > 0

    @property
    def is_position_loop(self) -> bool:
        """Tracks a position reference (its first state is a position error)."""
        return self.states[0].role == "position"

    @property
    def n_plant(self) -> int:
        """Number of plant states (the internal-model states follow them in z)."""
        return len(self.states)

    @property
    def n_state(self) -> int:
        """Length of ``z = [plant states, internal-model states]``: the length of Q and K."""
        return self.n_plant + self.im_order

    @property
    def im_state_names(self) -> tuple[str, ...]:
        return tuple(f"eta{i + 1}" for i in range(self.im_order))

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the entries of z, in order."""
        return tuple(s.name for s in self.states) + self.im_state_names

    @property
    def model_states(self) -> tuple[str, ...]:
        """The rigid-body model states of the subsystem, in the loop's order."""
        return tuple(s.model for s in self.states)

    @property
    def output_word(self) -> str:
        """The output-struct word the loop writes."""
        return f"torque_nm[{self.axis}]" if self.actuator == "torque" else "thrust_n"

    @property
    def output_label(self) -> str:
        return f"torque {'xyz'[self.axis]}, N m" if self.actuator == "torque" else "thrust, N"

    @property
    def role_index(self) -> dict[str, int]:
        """Index in z of the plant state of each role the loop has."""
        return {s.role: i for i, s in enumerate(self.states)}

    @property
    def weights_doc(self) -> str:
        """What ``llc.<name>.q`` weighs, for the configuration reference."""
        im = f", eta1..{self.im_order}" if self.im_order else ""
        return f"{self.summary}: [{', '.join(s.name for s in self.states)}{im}]"

    @property
    def title(self) -> str:
        """One-line description of the loop for generated files and reports."""
        return f"{self.name} loop ({self.output_label}): z = [{', '.join(self.state_names)}]"


def _s(name, model, role, field, axis):
    return PlantState(name, model, role, field, axis)


#: The loops in their fixed order (the index of each is its place here).
LOOPS = (
    LoopStructure("roll", 0, "lateral (y) loop",
                  (_s("e_y", "y", "position", "pos_ned_m", 1), _s("v_y", "vy", "velocity", "vel_ned_mps", 1),
                   _s("phi", "phi", "angle", "euler_rad", 0), _s("phi_dot", "wx", "rate", "rates_body_rps", 0)),
                  "tau_x", "torque", 0, INTERNAL_MODEL_ORDER),
    LoopStructure("pitch", 1, "longitudinal (x) loop",
                  (_s("e_x", "x", "position", "pos_ned_m", 0), _s("v_x", "vx", "velocity", "vel_ned_mps", 0),
                   _s("theta", "theta", "angle", "euler_rad", 1),
                   _s("theta_dot", "wy", "rate", "rates_body_rps", 1)),
                  "tau_y", "torque", 1, INTERNAL_MODEL_ORDER),
    LoopStructure("yaw", 2, "heading loop",
                  (_s("psi", "psi", "angle", "euler_rad", 2), _s("psi_dot", "wz", "rate", "rates_body_rps", 2)),
                  "tau_z", "torque", 2, 0),
    LoopStructure("vertical", 3, "vertical loop",
                  (_s("e_z", "z", "position", "pos_ned_m", 2), _s("v_z", "vz", "velocity", "vel_ned_mps", 2)),
                  "T", "thrust", 0, INTERNAL_MODEL_ORDER),
)

#: Loop name -> structure.
LOOP_BY_NAME = {lp.name: lp for lp in LOOPS}
LOOP_ORDER = tuple(lp.name for lp in LOOPS)
#: The loops that track a position reference (bandwidth, tracking and internal-model checks).
POSITION_LOOPS = tuple(lp.name for lp in LOOPS if lp.is_position_loop)
#: The loops with an internal model (one ``xi_<name>`` state field each).
INTERNAL_MODEL_LOOPS = tuple(lp.name for lp in LOOPS if lp.has_internal_model)

assert all(lp.index == i for i, lp in enumerate(LOOPS)), "loop index is its place in LOOPS"



def loops_markdown() -> str:
    """The declaration as a markdown table (firmware/CONTROLLER.md embeds it; a test keeps
    the two in step)."""
    rows = ["| loop | index | z | measured from | internal model | output |", "|---|---|---|---|---|---|"]
    for lp in LOOPS:
        meas = ", ".join(f"{s.word} - ref[{s.axis}]" if s.role == "position" else s.word
                         for s in lp.states)
        im = f"xi_{lp.name}[{lp.im_order}]" if lp.has_internal_model else "none"
        rows.append(f"| {lp.name} | {lp.index} | {', '.join(lp.state_names)} | {meas} | {im} | "
                    f"{lp.output_word} ({lp.input}) |")
    return "\n".join(rows)
