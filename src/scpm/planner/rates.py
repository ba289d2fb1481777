"""The rates b and b' of time laws at SC states, by automatic differentiation (compiled, batched).

b is the SC rate of a state, dq/dt = b n(q); b' = db/dt = b (D_q b . n) follows by one
forward-mode derivative of b along the null vector.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from scpm._cache import cached_jit
from scpm.mechanisms.base import Mechanism
from scpm.paths import Path
from scpm.planner.timelaw import PlannedLaw
from scpm.sc.nullspace import null_vector
from scpm.sc.timelaw import TimeLaw


@cached_jit
def law_rates(law: PlannedLaw, mech: Mechanism, path: Path, q):
    """b and b' = b (D_q b . n) for a batch of laws (leading axis) at q, shape (N, n+1): (L, N) each."""

    def one(law, q):
        def rate(u):
            return law.b(u, null_vector(mech, path, u), path.tangent(u[0]))

        null = null_vector(mech, path, q)
        b, db = jax.jvp(rate, (q,), (null,))
        return b, b * db

    return jax.vmap(lambda lw: jax.vmap(lambda u: one(lw, u))(q))(law)


@cached_jit
def user_rates(law: TimeLaw, mech: Mechanism, path: Path, q):
    """The user's b and d b / d sigma along +n at q, shape (N, n+1): (N,) each."""

    def one(q):
        def rate(u):
            return law.b(u, null_vector(mech, path, u), path.tangent(u[0]))

        return jax.jvp(rate, (q,), (null_vector(mech, path, q),))

    return jax.vmap(one)(q)


def stack_laws(laws: list[PlannedLaw]) -> PlannedLaw:
    """Laws of equal shapes, stacked along a new leading axis (a batch for :func:`law_rates`)."""
    return jax.tree_util.tree_map(lambda *leaves: jnp.stack(leaves), *laws)
