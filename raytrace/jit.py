"""Where Numba caches compiled kernels: a folder keyed by a hash of every kernel source.

Numba's on-disk cache keys each function on its own file's timestamp only; it does not see
changes in the modules that function calls. After an upgrade that changed the solver but not
the tracer, it would load the tracer's stale machine code, linked to the old solver. So the
cache lives in ``<NUMBA_CACHE_DIR or ~/.cache/raytrace>/numba-<hash of the kernel sources>``:
any change to any kernel module (or to the constants they compile in) starts a fresh cache.

Every module that defines ``@njit(cache=True)`` functions imports this module first.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import inspect
import os
import sys
import threading
import time
from collections import defaultdict

import llvmlite.binding as numba_binding
from numba.core import codegen as numba_codegen
from numba.core import config as numba_config
from numba.core import cpu as numba_cpu
from numba.core import errors as numba_errors
from numba.core import event as numba_event
from numba.core import inline_closurecall as numba_inline
from numba.core import ir as numba_ir
from numba.core import lowering as numba_lowering
from numba.core import ssa as numba_ssa
from numba.core import targetconfig as numba_targetconfig

_PACKAGE = os.path.dirname(os.path.abspath(__file__))
#: Modules whose constants are compiled into kernels without defining any themselves.
_CONSTANT_SOURCES = ("config.py", "layout.py")
_KERNEL_MARKERS = (b"@njit", b"@overload", b"@intrinsic")


def kernel_sources() -> list[str]:
    """Every module whose code or constants end up in compiled kernels (found, not listed:
    a new kernel module must not be forgotten)."""
    found = []
    for folder, _, files in os.walk(_PACKAGE):
        for name in files:
            if not name.endswith(".py"):
                continue
            path = os.path.join(folder, name)
            relative = os.path.relpath(path, _PACKAGE).replace(os.sep, "/")
            with open(path, "rb") as handle:
                text = handle.read()
            if relative in _CONSTANT_SOURCES or any(m in text for m in _KERNEL_MARKERS):
                found.append(relative)
    return sorted(found)


def kernel_hash() -> str:
    digest = hashlib.sha256()
    for name in kernel_sources():
        with open(os.path.join(_PACKAGE, name), "rb") as handle:
            digest.update(name.encode() + b"\0" + handle.read())
    return digest.hexdigest()[:16]


def cache_dir() -> str:
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "raytrace")
    plain = "-plain" if os.environ.get("RAYTRACE_PLAIN_NUMBA") == "1" else ""
    return os.path.join(base, f"numba-{kernel_hash()}{plain}")


numba_config.CACHE_DIR = cache_dir()


class _CompileDepth(numba_event.Listener):
    """How many Numba compilations are under way (nested: a kernel's callees compile while
    its types are inferred)."""

    depth = 0

    def on_start(self, event) -> None:
        _CompileDepth.depth += 1

    def on_end(self, event) -> None:
        _CompileDepth.depth -= 1


def _callees_skip_module_pipeline() -> None:
    """A callee's library gets the per-function optimization and Numba's cheap module pass,
    not LLVM's full module pipeline: its IR is linked into its caller's library, whose full
    pipeline optimizes it again with everything else linked there (Numba runs it on every
    library, so a kernel's solver was optimized once per level of the call tree above it).

    The entry point called from Python (a compilation not nested in another) keeps the full
    pipeline, so the kernels' machine code gets the same optimization as before. Measured
    cold (README "Cold start"). Skipped, with no other effect, if Numba's codegen has changed
    shape."""
    library = getattr(numba_codegen, "CPUCodeLibrary", None)
    full = getattr(library, "_optimize_final_module", None)
    if full is None or getattr(full, "_raytrace", False) or not hasattr(
            numba_codegen, "remove_redundant_nrt_refct"):
        return

    def optimize_final_module(self) -> None:
        if _CompileDepth.depth <= 1:
            full(self)
            _no_code_for_llvm_inlined(self._final_module)
            return
        # Numba's own first step (numba/core/codegen.py: _optimize_final_module), alone
        codegen = self._codegen
        cheap, builder = codegen._module_pass_manager(
            loop_vectorize=codegen._loopvect, slp_vectorize=False, opt=codegen._opt_level,
            cost="cheap")
        with self._recorded_timings.record("Module passes (cheap optimization for refprune)",
                                           builder):
            cheap.run(self._final_module, builder)
        if not numba_config.LLVM_REFPRUNE_PASS:
            self._final_module = numba_codegen.remove_redundant_nrt_refct(self._final_module)
        if any(func.name in _LLVM_INLINED_NAMES for func in self._final_module.functions):
            # (the dead loads of dispatcher constants that Numba's lowering leaves must go
            # with their "dynamic globals" - process addresses, which make a library
            # uncachable - before the definition becomes available_externally)
            cleanup = numba_binding.create_new_module_pass_manager()
            cleanup.add_dead_code_elimination_pass()
            cleanup.add_global_dead_code_eliminate_pass()
            cleanup.run(self._final_module, builder)
        _no_code_for_llvm_inlined(self._final_module)

    optimize_final_module._raytrace = True
    numba_event.register("numba:compile", _CompileDepth())
    library._optimize_final_module = optimize_final_module


@contextlib.contextmanager
def as_callee(callee: bool = True):
    """Compiles from Python inside this block are treated as callees (Numba's cheap module
    pass, not LLVM's full pipeline): for kernels compiled ahead of the entry that will call
    them (raytrace/compile_share.py), whose IR is then optimized with the entry's."""
    if callee:
        _CompileDepth.depth += 1
    try:
        yield
    finally:
        if callee:
            _CompileDepth.depth -= 1


def _inlining_copies_scope_once() -> None:
    """``inline='always'`` copies the callee's IR block by block with ``copy.deepcopy``, and
    every block's copy copied the function's whole variable scope again (quadratic in the
    callee's size: 2.7 million deepcopy calls for figure_1's kernel). Here the scope is
    copied once per copy of the IR and shared by its blocks, as one deepcopy of all of them
    would share it.

    It then copies that copy again (``callee_ir_original``, "an unmutated copy of the
    callee_ir to return"), which both of its callers in Numba (InlineInlinables and
    InlineOverloads: ``_, _, _, new_blocks = ...``) throw away: that second copy now shares
    the first copy's blocks instead (what it returns is the IR after inlining, not before).
    Skipped if Numba's inliner has changed shape."""
    worker = getattr(numba_inline, "InlineWorker", None)
    inline_ir = getattr(worker, "inline_ir", None)
    if inline_ir is None or getattr(inline_ir, "_raytrace", False) or getattr(
            numba_inline, "copy", None) is not copy:
        return
    try:
        source = inspect.getsource(inline_ir)
    except (OSError, TypeError):
        source = ""
    # (the second copy is shared only where Numba makes and returns it as in 0.68)
    share_second = "callee_ir_original = copy_ir(callee_ir)" in source
    state = threading.local()

    class Copier:
        """``copy`` as numba's inliner sees it: Block copies during inline_ir share the
        scope's copy."""

        def __getattr__(self, name):
            return getattr(copy, name)

        @staticmethod
        def deepcopy(item, memo=None):
            scopes = getattr(state, "scopes", None)
            if scopes is None or memo is not None or not isinstance(item, numba_ir.Block):
                return copy.deepcopy(item, memo)
            if share_second and id(item) in state.made:
                return item  # (the copy of a copy: callee_ir_original, thrown away)
            seeded = scopes.get(id(item.scope))
            if seeded is None:  # the first block of this IR: copy its scope (and its vars)
                seeded = {}
                copy.deepcopy(item.scope, seeded)
                scopes[id(item.scope)] = seeded
            copied = copy.deepcopy(item, dict(seeded))
            state.made.add(id(copied))
            return copied

    def patched(self, *args, **kwargs):
        outer = getattr(state, "scopes", None), getattr(state, "made", None)
        state.scopes = {}  # (inline_ir copies the callee twice: each copy has its own scope)
        state.made = set()
        try:
            return inline_ir(self, *args, **kwargs)
        finally:
            state.scopes, state.made = outer

    patched._raytrace = True
    numba_inline.copy = Copier()
    worker.inline_ir = patched


def _ssa_rewrites_only_blocks_that_name_the_variable() -> None:
    """Numba's SSA reconstruction fixes one variable at a time, and for each one it walks
    every statement of every block twice (fresh names for its definitions, then its uses):
    quadratic in the size of a function, and the big inlined kernels have thousands of blocks
    and hundreds of such variables (render_rows: about 1 s of figure_1's CPU). Here each pass
    visits only the blocks that define or use the variable; the others are copied as they are,
    which is what the handlers do to a statement that does not name it. The same statements,
    names and phi nodes come out (tests/test_jit.py compares the IR). Skipped if Numba's SSA
    module has changed shape."""
    ssa = numba_ssa
    needed = ("_run_ssa", "_make_states", "_run_ssa_block_pass", "_compute_phi_locations",
              "_iterated_domfronts", "_find_defs_violators", "_run_block_analysis",
              "_GatherDefsHandler", "_FreshVarHandler", "_FixSSAVars", "_CacheListVars",
              "compute_cfg_from_blocks")
    if not all(hasattr(ssa, name) for name in needed) or getattr(ssa._run_ssa, "_raytrace",
                                                                 False):
        return

    def rewrite(blocks, states, handler, labels):
        new = {}
        for label, block in blocks.items():
            copied = numba_ir.Block(scope=block.scope, loc=block.loc)
            if label in labels:
                states["label"] = label
                states["block"] = block
                copied.body = list(ssa._run_ssa_block_pass(states, block, handler))
            else:
                copied.body = list(block.body)
            new[label] = copied
        return new

    def run_ssa(blocks):
        if not blocks:
            return {}
        cfg = ssa.compute_cfg_from_blocks(blocks)
        df_plus = ssa._iterated_domfronts(cfg)
        violators = ssa._find_defs_violators(blocks, cfg)
        defs, uses = {}, {}
        ssa._run_block_analysis(blocks, {"defs": defs, "uses": uses},
                                _GatherDefsOnce(defs, uses))
        cache_list_vars = ssa._CacheListVars()
        for name in violators:
            labels = uses.get(name, set()) | {label for _, label in defs.get(name, ())}
            states = ssa._make_states(blocks)
            states["varname"] = name
            states["defmap"] = defmap = defaultdict(list)
            blocks = rewrite(blocks, states, ssa._FreshVarHandler(), labels)
            states = ssa._make_states(blocks)
            states["varname"] = name
            states["defmap"] = defmap
            states["phimap"] = phimap = defaultdict(list)
            states["cfg"] = cfg
            states["phi_locations"] = ssa._compute_phi_locations(df_plus, defmap)
            blocks = rewrite(blocks, states, ssa._FixSSAVars(cache_list_vars), labels)
            for label, phis in phimap.items():
                blocks[label].body = phis + blocks[label].body
        if ssa.compute_cfg_from_blocks(blocks) != cfg:
            raise numba_errors.CompilerError("CFG mutated in SSA pass")
        return blocks

    class _GatherDefsOnce(ssa._GatherDefsHandler):
        """Numba's own gathering of definitions and uses, into plain dicts."""

        def __init__(self, defs, uses):
            self._defs, self._uses = defs, uses

        def on_assign(self, states, assign):
            self._defs.setdefault(assign.target.name, []).append((assign, states["label"]))
            for var in assign.list_vars():
                if var.name != assign.target.name:
                    self._uses.setdefault(var.name, set()).add(states["label"])

        def on_other(self, states, stmt):
            for var in stmt.list_vars():
                self._uses.setdefault(var.name, set()).add(states["label"])

    run_ssa._raytrace = True
    run_ssa.numba = ssa._run_ssa  # (Numba's own, for the test that compares them)
    ssa._run_ssa = run_ssa


def _flags_hash_and_values_without_properties() -> None:
    """Numba hashes the compile flags at every overload lookup during type inference (the key
    of each template's implementation cache), by building a dict of all ~40 options through
    their property getters: about 3% of figure_1's cold compile. ``values()`` now reads the
    options' stored values directly (what each getter does), and the hash, which is that of the
    sorted option *names* (``sorted`` of a dict), is computed once per class: the same values
    and the same hashes. Since every Flags hashes alike, each cache lookup also compares two
    Flags (``__eq__``: both ``values()`` dicts, 68,000 times for figure_1); two of one class
    with the same stored options are equal without building them. Skipped if Numba's
    TargetConfig has changed shape."""
    config_class = getattr(numba_targetconfig, "TargetConfig", None)
    values = getattr(config_class, "values", None)
    if values is None or getattr(values, "_raytrace", False) or "_values" not in getattr(
            config_class, "__slots__", ()):
        return
    hashes = {}

    def fast_values(self):
        stored = self._values
        return {name: stored.get(name, option.default) for name, option in self.options.items()}

    def fast_hash(self):
        cls = type(self)
        value = hashes.get(cls)
        if value is None:
            value = hashes[cls] = hash(tuple(sorted(self.options)))
        return value

    equal = config_class.__eq__

    def fast_equal(self, other):
        # the same class with the same stored values has the same values(); anything else is
        # compared as Numba does (an option stored at its default equals it unset)
        if type(other) is type(self) and self._values == other._values:
            return True
        return equal(self, other)

    fast_values._raytrace = True
    fast_values.numba = values  # (Numba's own, for the test that compares them)
    fast_hash.numba = config_class.__hash__
    fast_equal.numba = equal
    config_class.values = fast_values
    config_class.__hash__ = fast_hash
    config_class.__eq__ = fast_equal


def _slice_shape_errors_without_strings() -> None:
    """Assigning an array to a slice (``a[i:j] = b``) compiles Numba's error for unequal shapes,
    whose message is formatted in compiled code (``str`` of each extent, ``join``): that pulls
    in Numba's unicode implementation, about 2.3 s of CPU the first time (a function with two
    such assignments compiles in 2.8 s instead of 0.5 s), and the string code is linked into
    and optimized with every kernel that assigns a slice (the patch kernels). Here the error
    carries the two shapes as its arguments instead: the same ValueError, raised in the same
    case, reading ``('cannot assign slice from input of different size (input shape, slice
    shape):', (3,), (2,))`` instead of ``cannot assign slice of shape (2,) from input of shape
    (3,)``. Skipped if Numba's slice assignment has changed shape."""
    try:
        from numba.core import types as numba_types
        from numba.core.extending import overload
        from numba.np import arrayobj
    except ImportError:
        return
    stub = getattr(arrayobj, "raise_with_shape_context", None)
    setslice = getattr(arrayobj, "fancy_setslice", None)
    if stub is None or getattr(stub, "_raytrace", False) or setslice is None or not any(
            "raise_with_shape_context" in getattr(const, "co_names", ())
            for const in setslice.__code__.co_consts):
        return

    def raise_with_shape_context(src_shapes, index_shape):
        raise NotImplementedError

    @overload(raise_with_shape_context)
    def _shape_error(src_shapes, index_shape):
        if isinstance(src_shapes, numba_types.UniTuple) and isinstance(
                index_shape, numba_types.UniTuple):
            def impl(src_shapes, index_shape):
                raise ValueError("cannot assign slice from input of different size "
                                 "(input shape, slice shape):", src_shapes, index_shape)
            return impl
        return None

    raise_with_shape_context._raytrace = True
    raise_with_shape_context.numba = stub
    arrayobj.raise_with_shape_context = raise_with_shape_context


def _no_cfunc_wrappers() -> None:
    """No C-callable wrapper for ``@njit`` functions unless one asks for it (Numba makes one for
    every function, for use as a first-class function value, which the kernels never are; it is
    lowered, optimized and compiled to machine code with each of them). ``@cfunc`` sets its own
    flag after this default and keeps its wrapper."""
    options = getattr(numba_cpu, "CPUTargetOptions", None)
    finalize = getattr(options, "finalize", None)
    if finalize is None or getattr(finalize, "_raytrace", False):
        return

    def patched(self, flags, opts):
        finalize(self, flags, opts)
        if not flags.is_set("no_cfunc_wrapper"):
            flags.no_cfunc_wrapper = True

    patched._raytrace = True
    options.finalize = patched


#: (module, qualname) of the functions :func:`inlined_by_llvm` marks, and the LLVM names of
#: their compiled specializations
_LLVM_INLINED: set[tuple[str, str]] = set()
_LLVM_INLINED_NAMES: set[str] = set()


def inlined_by_llvm(dispatcher):
    """Marks an ``@njit`` function to be inlined into its callers by LLVM (its definition gets
    LLVM's ``alwaysinline``), not by Numba (``inline='always'`` copies the callee's Numba IR
    into each caller, where it is typed, lowered and optimized again as part of the caller).

    The function then compiles once per signature as a function of its own - cached on its
    own, a separate unit that another process could compile, its body not typed again for
    each caller - and the machine code has no call: LLVM's inliner puts the optimized body
    into the caller before the caller's own optimization. Numba's ``forceinline=True`` does
    the same for the function itself, but every callee compiled while it compiles inherits
    the flag (and keeps it in its cached overload for every other caller)."""
    func = dispatcher.py_func
    _LLVM_INLINED.add((func.__module__, func.__qualname__))
    return dispatcher


def _no_code_for_llvm_inlined(module) -> None:
    """The definitions of LLVM-inlined functions (:func:`inlined_by_llvm`) in their own
    library become ``available_externally``: kept in the IR that callers link (and inline),
    but given no machine code of their own, which nothing would call (they have no Python
    wrapper: ``no_cpython_wrapper=True``). A caller that did not inline one would fail to link
    (a missing symbol), not run other code."""
    for func in module.functions:
        if func.name in _LLVM_INLINED_NAMES and not func.is_declaration:
            func.linkage = "available_externally"


def _llvm_inlining_hook() -> None:
    lower = getattr(numba_lowering, "Lower", None)
    pre_lower = getattr(lower, "pre_lower", None)
    if pre_lower is None or getattr(pre_lower, "_raytrace", False):
        return

    def patched(self):
        pre_lower(self)
        desc = self.fndesc
        if (desc.modname, desc.qualname) in _LLVM_INLINED:
            attributes = self.builder.function.attributes
            attributes.add("alwaysinline")
            attributes.discard("noinline")
            _LLVM_INLINED_NAMES.add(desc.mangled_name)

    patched._raytrace = True
    lower.pre_lower = patched


_llvm_inlining_hook()
if os.environ.get("RAYTRACE_PLAIN_NUMBA") != "1":  # (=1: Numba as shipped, for A/B tests)
    _callees_skip_module_pipeline()
    _inlining_copies_scope_once()
    _ssa_rewrites_only_blocks_that_name_the_variable()
    _flags_hash_and_values_without_properties()
    _slice_shape_errors_without_strings()
    _no_cfunc_wrappers()


class CompileNotice:
    """Says on stderr that kernels are being compiled, if what runs between :meth:`start` and
    :meth:`stop` takes longer than ``after`` seconds.

    A load from the cache takes about 0.2 s, a compilation tens of seconds, so the delay tells
    them apart without reading Numba's cache index (which cannot say whether *this* scene's
    specialization - with or without solid regions - is in it)."""

    def __init__(self, enabled: bool, after: float = 2.0) -> None:
        self._timer = None
        self.said = False
        if enabled:
            self._timer = threading.Timer(after, self._say)
            self._timer.daemon = True

    def _say(self) -> None:
        self.said = True
        print("raytrace: compiling the render kernels for this machine (once per install or "
              "upgrade: about 28 s of CPU; 42 s for the first scene with solid "
              "regions, 75 s for the first with patches, over two processes; cached in "
              f"{cache_dir()})",
              file=sys.stderr, flush=True)

    def start(self) -> None:
        if self._timer is not None:
            self._timer.start()

    def stop(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None


class CompileWatch(numba_event.Listener):
    """While installed (``with CompileWatch(enabled) as watch``), adds up the seconds Numba
    spends compiling, on any thread and at any stage, in ``watch.seconds``; and says so on
    stderr (if ``enabled``) once a compilation has run for ``after`` seconds.

    Numba fires "numba:compile" only on a cache miss, so a cache load counts nothing and says
    nothing however slow the first rows are, and a compile in a later stage is still counted
    as compile time, not render time. Nested compilations (callees) count once.
    """

    def __init__(self, enabled: bool, after: float = 1.0) -> None:
        self.enabled = enabled
        self.after = after
        self.seconds = 0.0
        self._depth = 0
        self._since = 0.0
        self._notice: CompileNotice | None = None
        self._said = False

    def on_start(self, event) -> None:
        self._depth += 1
        if self._depth == 1:
            self._since = time.perf_counter()
            if self.enabled and not self._said:
                self._notice = CompileNotice(True, self.after)
                self._notice.start()

    def on_end(self, event) -> None:
        self._depth -= 1
        if self._depth == 0:
            self.seconds += time.perf_counter() - self._since
            self._stop_notice()

    def _stop_notice(self) -> None:
        if self._notice is not None:
            self._said = self._said or self._notice.said
            self._notice.stop()
            self._notice = None

    def __enter__(self) -> CompileWatch:
        numba_event.register("numba:compile", self)
        return self

    def __exit__(self, *exc) -> None:
        numba_event.unregister("numba:compile", self)
        self._stop_notice()
