"""The OCP's compiled functions specialised to one chain: :mod:`mpic.ocp.model` with the chain's
generated kinematics kernels (:func:`mpic.robot.codegen.chain_kernels`) in place of the generic
ones (the FK/Jacobian one reads the chain from the constant data).

:mod:`mpic.ocp.model` calls its kinematics through the module globals ``fk_jacobian_flat_kernel``
(only ``f`` evaluates kinematics), ``grad_wjv2_flat_kernel`` and ``grad_wjv_flat_kernel`` (the
products, on ``f``'s Jacobian in the scratch row). A copy of its source is imported per chain as
``mpic_ocp_model_<key>`` from the code cache (:func:`mpic._cache.import_generated`) and those
globals are rebound to the chain's generated kernels (:data:`KINEMATICS_GLOBALS`) before
anything is compiled; numba links globals statically, so the copy's functions inline the
generated kernels.
The copy's source also has the joint count compiled in: each :data:`N_STATEMENT` (how model.py
gets n) becomes ``n = <the chain's n>``, so the loops over the joints have a constant trip count
(~13 % off ``f`` and ``dfdx_vec``) and every offset into the constant data is a literal.
``<key>`` hashes model.py's text and the generated module's name (itself a hash of the chain's
generated source and the kinematics module), so the copy's numba cache can never hold another
chain's code, and the solver's cache key (which hashes the problem functions' globals) differs
per chain too. The constant data keeps the chain's transforms (the generic functions, the
derivative checker and the tests read them).
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from types import ModuleType

from mpic import _cache
from mpic.ocp import model as _model
from mpic.robot.chain import SerialChain
from mpic.robot.codegen import chain_kernels

__all__ = ["KINEMATICS_GLOBAL", "KINEMATICS_GLOBALS", "N_STATEMENT", "chain_model",
           "chain_model_source"]

KINEMATICS_GLOBAL = "fk_jacobian_flat_kernel"
"""The name of :mod:`mpic.ocp.model`'s kinematics kernel, rebound in each chain's copy."""

KINEMATICS_GLOBALS = {KINEMATICS_GLOBAL: "fk_jacobian",
                      "grad_wjv2_flat_kernel": "grad_wjv2",
                      "grad_wjv_flat_kernel": "grad_wjv"}
"""Each kinematics kernel :mod:`mpic.ocp.model` calls (its global name) and the generated
module's kernel it is rebound to in each chain's copy (:func:`mpic.robot.codegen.chain_kernels`)."""

N_STATEMENT = "n = u.shape[0]"
"""How :mod:`mpic.ocp.model` gets the joint count (the input's length); replaced by the chain's
constant in each copy, which makes every layout offset (:mod:`mpic.ocp.layout`) a literal."""


def chain_model_source(chain: SerialChain) -> str:
    """The source of ``chain``'s copy of :mod:`mpic.ocp.model` (the joint count compiled in)."""
    source = Path(_model.__file__).read_text()
    for name in KINEMATICS_GLOBALS:
        if name not in source:
            raise RuntimeError(f"mpic.ocp.model no longer calls {name}: update "
                               "mpic.ocp.chain_model")
    return source.replace(N_STATEMENT, f"n = {chain.n}  # the chain's joint count (generated)")


def chain_model(chain: SerialChain) -> ModuleType:
    """:mod:`mpic.ocp.model`'s functions (``f``, ``dfdx_vec``, ..., same signatures) compiled
    with ``chain``'s generated kinematics; one module per chain and process."""
    if not isinstance(chain, SerialChain):
        raise ValueError(f"chain: expected a SerialChain, got {type(chain).__name__}")
    kernels = chain_kernels(chain)
    source = chain_model_source(chain)
    key = hashlib.sha256((source + kernels.__name__).encode()).hexdigest()[:20]
    mod = _cache.import_generated("ocp", f"ocp_model_{key}", source)
    for name, generated in KINEMATICS_GLOBALS.items():
        if getattr(mod, name) is not getattr(kernels, generated):
            setattr(mod, name, getattr(kernels, generated))
    return mod
