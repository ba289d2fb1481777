"""Kinetic and potential energy of sub-chains and output link, and the generalized forces.

The unconstrained equation of motion of each sub-chain (eq. (15)) is written as
d(phi, phi', phi'') = M(phi) phi'' + c(phi, phi') + g(phi), and obtained here from the
sub-chain's Lagrangian by automatic differentiation:

    d = d/dt (dT/dphi') - dT/dphi + dV/dphi,

with d/dt a Jacobian-vector product along (phi', phi''). No inertia matrix or
Christoffel symbol is typed by hand.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

from scpm.dynamics.parameters import DynamicParameters
from scpm.mechanisms.base import Mechanism, cos_sin


def _rotate(rotation: Array, vector: Array) -> Array:
    """Apply a planar angle (shape ()) or a rotation matrix (3, 3) to a vector."""
    if rotation.ndim == 0:
        c, s = cos_sin(rotation)
        return jnp.stack([c * vector[0] - s * vector[1], s * vector[0] + c * vector[1]])
    return rotation @ vector


def _body_energy(frame_fn, coordinates, rates, mass, offset, inertia, gravity) -> tuple[Array, Array]:
    """(T, V) of one body whose frame (origin, rotation) is ``frame_fn(coordinates)``."""

    def com_and_rotation(u):
        origin, rotation = frame_fn(u)
        return origin + _rotate(rotation, offset), rotation

    (com, rotation), (velocity, rotation_rate) = jax.jvp(com_and_rotation, (coordinates,), (rates,))
    kinetic = 0.5 * mass * jnp.sum(velocity**2)
    if rotation.ndim == 0:
        kinetic = kinetic + 0.5 * inertia * rotation_rate**2
    else:
        skew = rotation.T @ rotation_rate  # body angular velocity, as a skew matrix
        omega = jnp.stack([skew[2, 1], skew[0, 2], skew[1, 0]])
        kinetic = kinetic + 0.5 * omega @ inertia @ omega
    return kinetic, -mass * jnp.dot(gravity, com)


def chain_energy(mech: Mechanism, params: DynamicParameters, i: int, phi: Array, dphi: Array) -> tuple[Array, Array]:
    """(T_i, V_i) of sub-chain i [J]; phi, dphi shape (k,), rad and rad/s.

    With ``distribute_output`` the chain also carries 1/n of the output body, moving
    with the output pose that this chain's forward kinematics gives (eq. (16)).
    """
    bodies = params.chains
    kinetic, potential = jnp.zeros(()), jnp.zeros(())
    for b, link in enumerate(bodies.link):
        frame = lambda u, link=link: tuple(part[link] for part in mech.link_frames(i, u))  # noqa: E731
        t, v = _body_energy(frame, phi, dphi, bodies.mass[i, b], bodies.offset[i, b], bodies.inertia[i, b], params.gravity)
        kinetic, potential = kinetic + t, potential + v
    if params.distribute_output:
        share = 1.0 / mech.n
        frame = lambda u: mech.output_frame(mech.sub_chain_output(i, u))  # noqa: E731
        out = params.output
        t, v = _body_energy(frame, phi, dphi, share * out.mass, out.offset, share * out.inertia, params.gravity)
        kinetic, potential = kinetic + t, potential + v
    return kinetic, potential


def output_energy(mech: Mechanism, params: DynamicParameters, x: Array, dx: Array) -> tuple[Array, Array]:
    """(T_x, V_x) of the output body at pose x moving with dx [J] (zero when distributed)."""
    if params.distribute_output:
        return jnp.zeros(()), jnp.zeros(())
    out = params.output
    return _body_energy(mech.output_frame, x, dx, out.mass, out.offset, out.inertia, params.gravity)


def generalized_forces(energy, z: Array, dz: Array, ddz: Array) -> Array:
    """M(z) z'' + c(z, z') + g(z) from ``energy(z, dz) -> (T, V)`` by autodiff; shape like z."""
    kinetic = lambda u, du: energy(u, du)[0]  # noqa: E731
    momentum = jax.grad(kinetic, argnums=1)
    _, momentum_rate = jax.jvp(momentum, (z, dz), (dz, ddz))
    potential_gradient = jax.grad(lambda u: energy(u, dz)[1])(z)
    return momentum_rate - jax.grad(kinetic, argnums=0)(z, dz) + potential_gradient
