"""The held-out movements of the forward-model benchmarks' novel parts: movements that no
model was trained on (the paper's circle, the figure eight and triangle of
:mod:`benchmarks.paper.novel`, :data:`nao_observe_env.geometry.family.HELD_OUT_SHAPES`,
and held-out members of a movement family)."""

from __future__ import annotations

__all__ = ["NOVEL_EPISODE_SEEDS", "NOVEL_MEMBERS", "held_out_movements"]

#: Held-out members of the forward model's movement family in the novel parts.
NOVEL_MEMBERS = 3
#: Episode seeds (from ``benchmarks.common.fill_in.FIRST_SEED``) of each held-out movement x
#: colour in ``benchmarks.occlusion``'s novel part.
NOVEL_EPISODE_SEEDS = 2


def held_out_movements(family: str, use: str = "test", members: int = NOVEL_MEMBERS) -> list[str]:
    """The movements of the novel part: with ``use="test"`` the paper's circle, the figure
    eight and triangle (``HELD_OUT_SHAPES``) and ``members`` held-out members of
    ``family`` (seeds from 2000); with ``use="dev"`` development members only (seeds from
    1000, what recipes are chosen on). Registers the figure eight and triangle."""
    from nao_observe_env.geometry.family import HELD_OUT_SHAPES, member_names
    from nao_observe_env.geometry.primitives import PRIMITIVES, register_primitive

    for name, fn in HELD_OUT_SHAPES.items():
        if name not in PRIMITIVES:
            register_primitive(name, fn)
    own = list(member_names(family, members, use=use))
    return ["circle", *HELD_OUT_SHAPES, *own] if use == "test" else own
