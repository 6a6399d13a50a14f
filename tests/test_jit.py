"""raytrace/jit.py's adjustments to Numba (README "Cold start"): a callee's library skips LLVM's
full module pipeline while the entry's keeps it, @njit functions get no C wrapper,
inline='always' still inlines a callee of many blocks correctly, the SSA reconstruction (which
visits only the blocks naming each variable) gives Numba's own IR, the compile flags hash and
compare as Numba's own do, a slice assigned from an array of another shape raises
ValueError naming both shapes, and a function marked inlined_by_llvm is inlined into its
caller by LLVM and gets no machine code of its own. Tiny functions compiled without a cache:
about a second."""

from __future__ import annotations

import numpy as np
from numba import njit
from numba.core import config as numba_config

from raytrace import jit  # (applies the adjustments)

FULL = "Module passes (full optimization)"
CHEAP = "Module passes (cheap optimization for refprune)"


@njit(inline="always")
def _clamped_sum(values, lo, hi):
    total = 0.0
    for v in values:  # a loop and branches: several blocks to copy
        if v < lo:
            total += lo
        elif v > hi:
            total += hi
        else:
            total += v
    return total


@njit
def _callee(x):
    return x * x + 1.0


@njit
def _entry(values, lo, hi):
    return _clamped_sum(values, lo, hi) + _callee(lo) + _clamped_sum(values, hi, hi)


def _pass_names(dispatcher) -> set[str]:
    (sig,) = dispatcher.signatures
    return {record.name for record in dispatcher.get_metadata(sig)["llvm_pass_timings"]}


def test_the_entry_alone_runs_the_full_module_pipeline(monkeypatch):
    monkeypatch.setattr(numba_config, "LLVM_PASS_TIMINGS", True)
    values = np.array([-2.0, 0.5, 3.0, 1.0])
    assert _entry(values, 0.0, 2.0) == (0.0 + 0.5 + 2.0 + 1.0) + 1.0 + 4 * 2.0
    entry, callee = _pass_names(_entry), _pass_names(_callee)
    assert FULL in entry and CHEAP in entry
    assert CHEAP in callee and FULL not in callee


@jit.inlined_by_llvm
@njit(no_cpython_wrapper=True)
def _llvm_inlined(values, k):
    total = 0.0
    for v in values:
        total += v * k if v > 0.0 else -v
    return total


@njit
def _calls_llvm_inlined(values):
    return _llvm_inlined(values, 2.0) + _llvm_inlined(values, 3.0)


def test_an_llvm_inlined_function_is_inlined_and_has_no_code_of_its_own():
    values = np.array([-2.0, 0.5, 3.0])
    assert _calls_llvm_inlined(values) == (2.0 + 1.0 + 6.0) + (2.0 + 1.5 + 9.0)
    (sig,) = _llvm_inlined.signatures
    own = _llvm_inlined.overloads[sig].library
    (name,) = [f.name for f in own._final_module.functions if "_llvm_inlined" in f.name
               and not f.is_declaration]
    assert name in jit._LLVM_INLINED_NAMES
    definition = own._final_module.get_function(name)
    assert definition.linkage.name == "available_externally"  # (no machine code there)
    assert "alwaysinline" in str(definition).split("{")[0]
    (entry_sig,) = _calls_llvm_inlined.signatures
    caller = _calls_llvm_inlined.overloads[entry_sig].library.get_llvm_str()
    calls = [line for line in caller.splitlines() if name in line and "call " in line]
    assert not calls, calls
    assert "fmul" in caller  # (the callee's arithmetic, now in the caller)


def test_njit_functions_have_no_c_wrapper():
    _callee(2.0)
    (sig,) = _callee.signatures
    library = _callee.overloads[sig].library
    names = [f.name for f in library._final_module.functions if not f.is_declaration]
    assert any("_callee" in n for n in names)
    assert not any(n.startswith("cfunc.") for n in names), names


def _ir_text(blocks) -> str:
    return "\n".join(f"{label}:\n" + "\n".join(str(stmt) for stmt in block.body)
                     for label, block in sorted(blocks.items()))


def test_ssa_reconstruction_gives_numbas_ir():
    import copy

    from numba.core import ssa
    from numba.core.compiler import run_frontend

    from raytrace.geometry.implicit import compose
    from raytrace.solvers.sturm import build_sturm

    assert getattr(ssa._run_ssa, "_raytrace", False)
    for function in (compose, build_sturm, _clamped_sum):  # loops, branches, reassignments
        blocks = run_frontend(function.py_func).blocks
        ours = ssa._run_ssa(copy.deepcopy(blocks))
        numbas = ssa._run_ssa.numba(copy.deepcopy(blocks))
        assert "phi(" in _ir_text(numbas)
        assert _ir_text(ours) == _ir_text(numbas)


def test_flags_hash_and_values_are_numbas():
    from numba.core.compiler import Flags
    from numba.core.targetconfig import TargetConfig

    assert getattr(TargetConfig.values, "_raytrace", False)
    plain, tuned = Flags(), Flags()
    tuned.nrt = True
    tuned.error_model = "numpy"
    tuned.no_cfunc_wrapper = True
    for flags in (plain, tuned):
        assert flags.values() == TargetConfig.values.numba(flags)
        assert hash(flags) == TargetConfig.__hash__.numba(flags)
    assert plain != tuned and plain == Flags() and tuned.values()["error_model"] == "numpy"
    assert len({plain: 1, tuned: 2, Flags(tuned): 3}) == 2
    explicit = Flags()  # an option stored at its default: equal to it unset, as in Numba
    explicit.nrt = Flags().nrt
    other = Flags(tuned)
    other.error_model = "python"
    pairs = [(a, b) for a in (plain, tuned, explicit, other, Flags(tuned))
             for b in (plain, tuned, explicit, other)]
    for a, b in pairs:
        assert (a == b) == TargetConfig.__eq__.numba(a, b), (a, b)
    assert explicit == plain and tuned != other and Flags(tuned) == tuned
    assert (plain == 1) is False



@njit
def _assign_slices(a, b, c, d):
    a[1:3] = b
    c[:, 0] = d
    return a.sum() + c.sum()


def test_slice_assignment_raises_numbas_error_with_both_shapes():
    from numba.np import arrayobj

    assert getattr(arrayobj.raise_with_shape_context, "_raytrace", False)
    assert _assign_slices(np.zeros(4), np.ones(2), np.zeros((3, 2)), np.ones(3)) == 5.0
    for args, shapes in (((np.zeros(4), np.ones(3), np.zeros((3, 2)), np.ones(3)), "(3,), (2,)"),
                         ((np.zeros(4), np.ones(2), np.zeros((3, 2)), np.ones(2)), "(2,), (3,)")):
        try:
            _assign_slices(*args)
        except ValueError as error:
            assert "cannot assign slice" in str(error) and shapes in str(error), error
        else:
            raise AssertionError("no ValueError")
        # Numba's own (plain Python semantics of NumPy): the same case is an error there too
        try:
            _assign_slices.py_func(*args)
        except ValueError:
            pass
        else:
            raise AssertionError("NumPy accepted it")
