"""The contact law's parameters of one material, and the floor's (and walls') material whose
unset keys follow the discs'. The laws themselves are in laws.py and docs/laws.md."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field, fields

from .. import laws
from ..laws import CLIPPED_MIN_RESTITUTION
from .checks import boolean, fail, in_range, is_number, non_negative, one_of, positive


@dataclass(frozen=True)
class Material:
    """Contact law parameters (docs/MODEL.md sections 3 and 4).

    k_n, k_t: normal and tangential stiffness (N/m). restitution: the rebound ratio a user
    measures in a binary impact, in (0, 1]; the damping gamma_n is derived from it per pair.
    mu_s, mu_d: static and dynamic friction coefficients (mu_d <= mu_s). eps: stick velocity of
    the epsilon-criterion (m/s). gamma_t: tangential damping (N s/m), or "paper" for
    2 sqrt(m k_t) with m the smaller mass of the pair. clip_normal: no attractive normal force.
    tangential: "stick-slip" (the paper's law, docs/MODEL.md section 4) or "coulomb-spring" (the
    linear history spring capped at mu_s |F_n|, LAMMPS gran/hooke/history; mu_d and eps unused).
    rolling: rolling resistance with rotation = true, "none", "constant" (a constant
    directional torque mu_r R_eff F_n) or "elastic-plastic" (Ai et al. 2011, a spring-dashpot
    capped at mu_r R_eff F_n, with damping ratio eta_r). normal: "hooke" (the paper's linear
    spring, k_n) or "hertz" (Hertz-Mindlin, docs/laws.md section 4: the stiffnesses follow from
    youngs_modulus (Pa) and poisson_ratio, in [0, 0.5), both required, and k_n and k_t are
    unused; Mindlin's k_t = 8 G* a replaces k_t for either tangential law, and Tsuji's dashpot
    is derived from the restitution). The laws are in docs/laws.md.
    """

    k_n: float = 1e5
    k_t: float = 1e5
    restitution: float = 0.5
    mu_s: float = 0.5
    mu_d: float = 0.4
    eps: float = 1e-2
    gamma_t: float | str = "paper"
    clip_normal: bool = True
    tangential: str = "stick-slip"
    rolling: str = "none"
    mu_r: float = 0.0
    eta_r: float = 0.3
    normal: str = "hooke"
    youngs_modulus: float | None = None
    poisson_ratio: float | None = None

    def validate(self, prefix: str = "material") -> None:
        positive(f"{prefix}.k_n", self.k_n)
        positive(f"{prefix}.k_t", self.k_t)
        e = self.restitution
        in_range(f"{prefix}.restitution", e, 0, 1, high_open=False)
        non_negative(f"{prefix}.mu_s", self.mu_s)
        non_negative(f"{prefix}.mu_d", self.mu_d)
        if self.mu_d > self.mu_s:
            fail(f"{prefix}.mu_d", f"must not exceed mu_s ({self.mu_s}), got {self.mu_d}")
        positive(f"{prefix}.eps", self.eps)
        if not (isinstance(self.gamma_t, str) and self.gamma_t == "paper"):
            if not is_number(self.gamma_t) or self.gamma_t < 0:
                fail(f"{prefix}.gamma_t", f"must be \"paper\" or a finite number >= 0, got {self.gamma_t!r}")
        boolean(f"{prefix}.clip_normal", self.clip_normal)
        if self.clip_normal and e < CLIPPED_MIN_RESTITUTION and self.normal != "hertz":
            fail(
                f"{prefix}.restitution",
                f"with clip_normal = true the smallest reachable restitution is "
                f"{CLIPPED_MIN_RESTITUTION:.4f} (critical damping); got {e}",
            )
        one_of(f"{prefix}.tangential", self.tangential, laws.TANGENTIAL_LAWS)
        one_of(f"{prefix}.rolling", self.rolling, laws.ROLLING_LAWS)
        non_negative(f"{prefix}.mu_r", self.mu_r)
        in_range(f"{prefix}.eta_r", self.eta_r, 0, 1, low_open=False, high_open=False)
        one_of(f"{prefix}.normal", self.normal, laws.NORMAL_LAWS)
        if self.normal == "hertz":
            for key in ("youngs_modulus", "poisson_ratio"):
                if getattr(self, key) is None:
                    fail(f"{prefix}.{key}", f"is required with {prefix}.normal = \"hertz\" (Young's modulus in "
                         f"Pa, Poisson's ratio in [0, 0.5))")
        if self.youngs_modulus is not None:
            positive(f"{prefix}.youngs_modulus", self.youngs_modulus)
        if self.poisson_ratio is not None:
            in_range(f"{prefix}.poisson_ratio", self.poisson_ratio, 0, 0.5, low_open=False)
        if self.normal == "hertz":
            if self.clip_normal and e < laws.HERTZ_CLIPPED_MIN_RESTITUTION:
                fail(f"{prefix}.restitution", f"with normal = \"hertz\" and clip_normal = true the smallest "
                     f"restitution allowed is {laws.HERTZ_CLIPPED_MIN_RESTITUTION} (Tsuji's alpha up to "
                     f"{laws.HERTZ_MAX_ALPHA}); got {e}")
            if self.rolling == "elastic-plastic":
                fail(f"{prefix}.rolling", "\"elastic-plastic\" scales its rolling stiffness with the linear k_n "
                     "and is not defined with normal = \"hertz\": use \"constant\" or normal = \"hooke\"")

    @property
    def zeta(self) -> float:
        """Normal damping ratio whose measured rebound ratio is `restitution`."""
        return laws.damping_ratio(self.restitution, self.clip_normal)

    @property
    def hertz_constants(self) -> tuple[float, float, float]:
        """(k_hertz = 4/3 E*, 8 G*, Tsuji's alpha) of a Hertzian material (docs/laws.md section 4):
        F_n = k_hertz a delta - alpha sqrt(m_eff k_hertz a) v_n, k_t = 8 G* a."""
        return (4.0 / 3.0 * laws.hertz_modulus(self.youngs_modulus, self.poisson_ratio),
                8.0 * laws.mindlin_modulus(self.youngs_modulus, self.poisson_ratio),
                laws.hertz_damping_coefficient(self.restitution, self.clip_normal))


def _resolve(self, material: Material) -> Material:
    """The floor's material: every field set here, the rest from `material`."""
    overrides = {f.name: getattr(self, f.name) for f in fields(self)}
    return dataclasses.replace(material, **{k: v for k, v in overrides.items() if v is not None})


# The medium's own material: the fields of Material, each unset (None) unless given, so that
# it follows cfg.material. Made from Material's fields, so a new material parameter is one edit.
FloorMaterial = dataclasses.make_dataclass(
    "FloorMaterial",
    [(f.name, f"{f.type} | None", field(default=None)) for f in fields(Material)],
    frozen=True,
    namespace={"resolve": _resolve, "__doc__": "The medium's own material: any field left unset "
               "(None) follows cfg.material.", "__module__": __name__},
)


def check_material(key: str, material: Material, rotation: bool) -> None:
    """A resolved material (the discs', the floor's, a wall's): its values, and rolling
    resistance only with rotation."""
    material.validate(key)
    if material.rolling != "none" and not rotation:
        fail(f"{key}.rolling", f"'{material.rolling}' acts on the discs' rotation: set rotation = true")
