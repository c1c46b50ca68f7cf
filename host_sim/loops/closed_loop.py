"""The closed loop: plant, ARVA receiver and one controller implementation, tick by tick at 250 Hz.

Each tick: the receiver hands over its held reading, the measured state (true state plus the
configured sensor noise) is rounded to float32 into an INPUT_DTYPE record, the controller
ticks, and its thrust and torques are held over the plant's RK4 substeps.  Everything is
recorded at the controller rate (about 100 bytes per tick: 15 MB for 600 s), so metrics and
figures see exactly what the controller saw and did.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from arva_es.host_sim.plant.receiver import ArvaSensor
from arva_es.host_sim.controllers.protocol import INPUT_DTYPE, OUTPUT_DTYPE, Controller
from arva_es.host_sim.plant.faults import MAX_TILT_RAD, FaultInjector, FaultScenario
from arva_es.host_sim.plant.quadrotor import N_MEAS, Quadrotor

NOISE_CHUNK = 5000


@dataclass
class SimResult:
    """Recorded closed-loop run; arrays are indexed by controller tick ``k`` (time ``k * dt``).

    Attributes
    ----------
    time_s : (n,) float64
    true_state : (n, 12) float64
        True ``[p, v, ZYX euler, w]`` of the vehicle when tick ``k`` was computed.
    inputs, outputs : (n,) INPUT_DTYPE / OUTPUT_DTYPE
        What the controller received and returned.
    arva_time_s, arva_field, arva_y : (m,) float64
        The ARVA samples delivered (``arva_new`` ticks), ``|h_m|`` and ``1/cbrt(|h_m|)``.
    """

    design: object
    controller: str
    seed: int
    dt: float
    time_s: np.ndarray
    true_state: np.ndarray
    inputs: np.ndarray
    outputs: np.ndarray
    wall_s: float
    extra: dict = field(default_factory=dict)
    faults: FaultScenario | None = None
    aborted: str | None = None

    @property
    def steps(self) -> int:
        return len(self.time_s)

    @property
    def duration_s(self) -> float:
        return self.steps * self.dt

    @property
    def pos_ned(self) -> np.ndarray:
        return self.true_state[:, 0:3]

    @property
    def vel_ned(self) -> np.ndarray:
        return self.true_state[:, 3:6]

    # A result is not changed once recorded, so what several judges read of a whole run is
    # computed once (a 600 s run has 150 000 ticks); dataclasses.replace starts afresh.

    @cached_property
    def ref_ned(self) -> np.ndarray:
        """The position reference in double (computed once)."""
        return self.outputs["ref_ned_m"].astype(float)

    @property
    def ref_plane(self) -> np.ndarray:
        return self.outputs["ref_plane_m"].astype(float)

    @cached_property
    def pos_plane(self) -> np.ndarray:
        """Drone position in search-plane coordinates ``[x_p, y_p, z_p]`` (computed once)."""
        return self.design.geometry.ned_to_plane(self.pos_ned)

    @property
    def arva_mask(self) -> np.ndarray:
        return self.inputs["arva_new"] != 0

    @property
    def arva_time_s(self) -> np.ndarray:
        return self.time_s[self.arva_mask]

    @property
    def arva_field(self) -> np.ndarray:
        return self.inputs["field_strength"][self.arva_mask].astype(float)

    @property
    def arva_y(self) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            return 1.0 / np.cbrt(self.arva_field)

    @property
    def realtime_factor(self) -> float:
        return self.duration_s / self.wall_s if self.wall_s > 0 else float("inf")


def sensor_noise_sigma(design) -> np.ndarray:
    """Per-component standard deviation of the noise on the 12 measured states."""
    s = design.config.sim
    return np.repeat([s.noise_position_m, s.noise_velocity_mps, s.noise_angle_rad, s.noise_rate_rps], 3)


def simulate(design, controller: Controller, duration_s: float, seed: int = 1, on_tick=None,
             sensor: ArvaSensor | None = None, plant: Quadrotor | None = None,
             start_ned=None, faults: FaultScenario | None = None,
             stop_when_flipped: bool = False, locate=None) -> SimResult:
    """Fly ``controller`` against the simulated vehicle and receiver.

    Parameters
    ----------
    design : design.Design
    controller : Controller
        Any MIL, SIL or PIL implementation; it is reset first.
    duration_s : float
        Simulated time; ``round(duration_s / dt)`` ticks.
    seed : int
        Seeds one numpy Generator used for the ARVA noise and the sensor noise.
    on_tick : callable, optional
        ``on_tick(k, inp, out)`` after every controller tick (0-d records; do not keep them,
        they are reused: copy what you need).
    sensor, plant : optional
        Pre-built receiver (e.g. with dropouts) and vehicle (e.g. with other drag or wind).
    start_ned : 3 floats, optional
        Start position (default ``scenario.start_ned_m``); the vehicle starts level, at rest,
        with its rotors at hover thrust.
    faults : FaultScenario, optional
        Faults and off-nominal conditions applied to the measurements (host_sim/plant/faults.py
        states the semantics); its start offset and velocity, EMI and noise scales and wind
        are applied here too.  A run whose plant refuses a command (non-finite) ends there,
        with ``aborted`` set and the arrays cut to the ticks flown.
    stop_when_flipped : bool
        End the run (``aborted = "flipped"``) on the first tick whose true tilt exceeds
        90 deg (campaigns: the verdict is known, the rest is wasted time).
    locate : host_sim.locate_run.LocateFeed, optional
        The localisation unit run in the loop as the firmware's caller runs it: its latest
        estimate goes into every input (the mission's DIG phase), the accepted samples into
        it; its track is ``extra["locate"]``.  Without it the inputs offer no dig point and
        the mission never leaves the ES.

    Returns
    -------
    SimResult
    """
    if not np.isfinite(duration_s) or duration_s <= 0:
        raise ValueError(f"duration must be a positive number of seconds, got {duration_s}")
    dt = design.rates.ts_llc
    n = int(round(duration_s / dt))
    rng = np.random.default_rng(seed)
    fs = faults if faults is not None else FaultScenario()
    inject = FaultInjector(fs, design) if faults is not None else None
    resets = inject is not None and inject.signals_resets
    sim_cfg = design.config.sim
    if sensor is None:
        sensor = ArvaSensor(design, rng, noise_max=fs.emi_scale * sim_cfg.arva_noise_max,
                            bias=fs.emi_scale * np.asarray(sim_cfg.arva_bias, dtype=float))
    if plant is None:
        plant = Quadrotor(design) if fs.wind_ned_mps is None else Quadrotor(design, wind_ned=tuple(fs.wind_ned_mps))
    start = design.config.scenario.start_ned_m if start_ned is None else start_ned
    plant.reset(np.asarray(start, dtype=float) + np.asarray(fs.start_offset_ned_m, dtype=float),
                vel_ned=np.asarray(fs.start_velocity_ned_mps, dtype=float))
    controller.reset()
    if locate is not None:
        locate.reset()

    true_state = np.empty((n, N_MEAS))
    inputs = np.zeros(n, INPUT_DTYPE)
    outputs = np.zeros(n, OUTPUT_DTYPE)
    buf = np.zeros(1, INPUT_DTYPE)
    inp = buf.reshape(())
    f_in = buf.view(np.float32)
    i_in = buf.view(np.int32)
    sigma = sensor_noise_sigma(design) * fs.noise_scale
    noisy = bool(np.any(sigma > 0))
    noise = np.zeros((0, N_MEAS))

    x = plant.x
    meas = plant.meas
    aborted = None
    cos_flip = np.cos(MAX_TILT_RAD)
    wall0 = time.perf_counter()
    for k in range(n):
        t = k * dt
        true_state[k] = meas
        h, new = sensor.tick(k, t, x[0:3])
        if noisy:
            j = k % NOISE_CHUNK
            if j == 0:
                noise = rng.standard_normal((NOISE_CHUNK, N_MEAS)) * sigma
            m = meas + noise[j]
        else:
            m = meas
        if inject is not None:
            m = inject.measurement(t, m)
            h, new = inject.arva(t, h, new)
        f_in[:12] = m
        f_in[12] = h
        i_in[13] = new
        if resets:
            xy, dxy, z, dz = inject.reset_words(t)
            inp["xy_reset_counter"], inp["delta_xy_m"], inp["z_reset_counter"], inp["delta_z_m"] = xy, dxy, z, dz
        if locate is not None:
            locate.fill(inp)
        out = controller.tick(inp)
        inputs[k] = inp
        outputs[k] = out
        if locate is not None:
            locate.after_tick(k, inp, out)
        if on_tick is not None:
            on_tick(k, inp, out)
        u = out.reshape(1).view(np.float32)
        if stop_when_flipped and not np.cos(meas[6]) * np.cos(meas[7]) > cos_flip:
            aborted, n = "flipped", k + 1
            break
        try:
            meas = plant.step(u[0], u[1:4])
        except ValueError as exc:           # non-finite command: the run ends here
            aborted, n = str(exc), k + 1
            break
    wall = time.perf_counter() - wall0
    result = SimResult(design=design, controller=getattr(controller, "name", type(controller).__name__),
                       seed=seed, dt=dt, time_s=np.arange(n) * dt, true_state=true_state[:n],
                       inputs=inputs[:n], outputs=outputs[:n], wall_s=wall, faults=faults,
                       aborted=aborted)
    if locate is not None:
        result.extra["locate"] = locate.track()
    return result
