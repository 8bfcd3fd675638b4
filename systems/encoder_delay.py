"""The motor encoders' dead time (a model effect, RobotEffects.encoder_delay): a compiled
shift register.

The reading at t_k is the position of `delay` seconds ago, d = delay / h = i + f plant
steps (h the plant's step):

    y(t_k) = (1 - f) u(t_{k-i}) + f u(t_{k-i-1})

a Drake discrete LinearSystem stepped with the plant: its state holds the last i + 1
inputs, x = [u(t_{k-1}); ...; u(t_{k-i-1})], shifted by one block per step; the output
reads the two blocks around the delay (D = the current input when i = 0). Compiled, so
the delay costs no Python at the plant's steps.
"""

import math

import numpy as np


def delay_steps(delay, step):
    """(i, f): the delay in whole plant steps and the fraction of the next one."""
    if not (math.isfinite(delay) and delay >= 0):
        raise ValueError(f"encoder_delay must be a finite number of seconds >= 0, got {delay}")
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"encoder delay: the plant step must be > 0 s, got {step}")
    steps = delay / step
    whole = math.floor(steps + 1e-9)  # 3.0000000001 steps are 3 steps
    fraction = max(0.0, steps - whole)
    if fraction < 1e-9:
        fraction = 0.0
    return whole, fraction


def make_encoder_delay(n, delay, step):
    """The LinearSystem of the module docstring for n encoders (input and output n)."""
    from pydrake.systems.primitives import LinearSystem

    whole, fraction = delay_steps(float(delay), float(step))
    blocks = whole + 1
    eye = np.eye(n)
    A = np.zeros((blocks * n, blocks * n))
    for b in range(1, blocks):  # block b takes block b - 1
        A[b * n:(b + 1) * n, (b - 1) * n:b * n] = eye
    B = np.zeros((blocks * n, n))
    B[:n] = eye  # block 0 takes the current input
    C = np.zeros((n, blocks * n))
    D = np.zeros((n, n))

    def read(age, weight):  # u(t_{k-age}) with this weight
        if age == 0:
            D[:] += weight * eye
        else:
            C[:, (age - 1) * n:age * n] += weight * eye

    read(whole, 1.0 - fraction)
    if fraction:
        read(whole + 1, fraction)
    system = LinearSystem(A, B, C, D, float(step))
    system.set_name("encoder_delay")
    return system


def set_history(system, context, position):
    """Start as if the encoders had read `position` (n) for the whole delay."""
    blocks = context.get_discrete_state_vector().size() // system.get_input_port().size()
    context.SetDiscreteState(np.tile(np.asarray(position, float), blocks))
