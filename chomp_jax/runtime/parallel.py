"""Sharding a batch axis over all JAX devices.

The batch axis of a run (problems x seeds) or of a sweep (hyperparameter combinations) is
laid out over a one-axis ``jax.sharding.Mesh`` of every device: batched arrays get
``NamedSharding(mesh, P("batch"))`` on their leading axis, shared ones (the robot, a planner
that is not swept) are replicated. A jitted, vmapped function then runs each device's slice of
the batch where it lies (computation follows the data). The batch is padded to a multiple of
the device count by repeating its last element, and the padding is cut off again afterwards.

On a single device every function here is the identity (no padding, no ``device_put``), so
nothing changes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

BATCH_AXIS = "batch"


def device_mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
    """Build a one-axis mesh named ``"batch"`` over the devices.

    Args:
      devices: the devices (default: ``jax.devices()``).

    Returns:
      A ``Mesh`` of shape (num_devices,).

    """
    devices = list(jax.devices() if devices is None else devices)
    return Mesh(np.array(devices), (BATCH_AXIS,))


def padded_size(n: int, mesh: Mesh | None) -> int:
    """Round a batch size up to a multiple of the mesh's device count.

    Args:
      n: batch size.
      mesh: the mesh, or None (one device).

    Returns:
      The smallest multiple of the device count that is >= ``n`` (``n`` on one device).

    """
    d = 1 if mesh is None else mesh.size
    return -(-n // d) * d


def pad_leading(tree: Any, size: int) -> Any:
    """Pad the leading axis of every leaf to ``size`` by repeating the last element.

    Repeating (rather than zeros) keeps padded members valid inputs: a padded problem is a
    real problem, a padded hyperparameter combination a real combination.

    Args:
      tree: pytree of arrays with a common leading axis of length n <= size.
      size: target length.

    Returns:
      The padded pytree (the input itself when n == size).

    """
    leaves = jax.tree.leaves(tree)
    if not leaves:
        return tree
    n = np.shape(leaves[0])[0]
    if n == size:
        return tree
    if n > size or n == 0:
        raise ValueError(f"cannot pad a batch of {n} to {size}")
    idx = np.minimum(np.arange(size), n - 1)

    def pad(x: Any) -> Any:
        if isinstance(x, np.ndarray):
            return x[idx]
        return jnp.asarray(x)[idx]

    return jax.tree.map(pad, tree)


def take_leading(tree: Any, n: int) -> Any:
    """Cut every leaf's leading axis to its first ``n`` entries (undoes ``pad_leading``)."""
    return jax.tree.map(lambda x: x[:n], tree)


def shard_leading(tree: Any, mesh: Mesh | None) -> Any:
    """Place every leaf with its leading axis split over the mesh's ``"batch"`` axis.

    Args:
      tree: pytree of arrays whose leading axis is a multiple of the device count.
      mesh: the mesh; None or a one-device mesh returns ``tree`` unchanged.

    Returns:
      The pytree of sharded ``jax.Array``s.

    """
    if mesh is None or mesh.size == 1:
        return tree
    sharding = NamedSharding(mesh, PartitionSpec(BATCH_AXIS))
    return jax.device_put(tree, sharding)


def replicate(tree: Any, mesh: Mesh | None) -> Any:
    """Place every leaf on every device of the mesh (unchanged on one device)."""
    if mesh is None or mesh.size == 1:
        return tree
    return jax.device_put(tree, NamedSharding(mesh, PartitionSpec()))


def sharded_batch_call(fn: Callable[..., Any], batched: Sequence[Any],
                       shared: Sequence[Any] = (), *, mesh: Mesh | None = None) -> Any:
    """Call ``fn(*batched, *shared)`` with the batch axis sharded over the devices.

    ``fn`` must map a leading batch axis of every ``batched`` argument to a leading batch axis
    of every output (a jitted ``jax.vmap``). The batch is padded to a multiple of the device
    count, sharded, and the outputs are cut back to the true batch size.

    Args:
      fn: jitted batched function.
      batched: pytrees with a common leading batch axis of length n.
      shared: pytrees without a batch axis (replicated).
      mesh: the mesh (default: ``device_mesh()`` over every device).

    Returns:
      ``fn``'s outputs for the n real members.

    """
    mesh = device_mesh() if mesh is None else mesh
    n = np.shape(jax.tree.leaves(batched)[0])[0]
    size = padded_size(n, mesh)
    args = [shard_leading(pad_leading(b, size), mesh) for b in batched]
    rest = [replicate(s, mesh) for s in shared]
    out = fn(*args, *rest)
    return out if size == n else take_leading(out, n)
