"""Plain-text and LaTeX descriptions of what stage 1 derived (used by ``romsynth inspect``).

This module only formats: it computes nothing that the model does not already hold.
"""

from __future__ import annotations

from collections.abc import Callable

import sympy as sp

from romsynth.model.symbolic import LieDerivatives, SymbolicModel

__all__ = ["describe_model", "describe_filter", "describe_synthesis"]


_MAX_PLAIN = 600


class _Writer:
    def __init__(self, latex: bool) -> None:
        self.latex = latex
        self.lines: list[str] = []

    def heading(self, text: str) -> None:
        if self.latex:
            self.lines += ["", f"\\subsection*{{{text}}}"]
        else:
            self.lines += ["", text, "-" * len(text)]

    def text(self, text: str) -> None:
        self.lines.append(text if not self.latex else text.replace("_", "\\_") + "\\\\")

    def math(self, label: str, value: object) -> None:
        if self.latex:
            self.lines.append(f"\\[ {label} = {sp.latex(value)} \\]")
            return
        rendered = _plain(value)
        if len(rendered) > _MAX_PLAIN:
            ops = (
                sp.count_ops(value)
                if not isinstance(value, sp.MatrixBase)
                else sum(sp.count_ops(e) for e in value)
            )
            rendered = rendered[: _MAX_PLAIN // 2] + f" ... ({ops} operations; --latex shows all)"
        if "\n" in rendered:
            self.lines.append(f"{label} =")
            self.lines += ["    " + row for row in rendered.splitlines()]
        else:
            self.lines.append(f"{label} = {rendered}")


def _plain(value: object) -> str:
    if isinstance(value, sp.MatrixBase):
        if value.shape[1] == 1:
            return "[" + ", ".join(sp.sstr(e) for e in value) + "]"
        return "\n".join("[" + ", ".join(sp.sstr(e) for e in row) + "]" for row in value.tolist())
    return sp.sstr(value)


def describe_model(model: SymbolicModel, latex: bool = False) -> str:
    """Describe the derived model as plain text, or as a LaTeX fragment."""
    w = _Writer(latex)
    for section in _SECTIONS:
        section(model, w)
    return "\n".join(w.lines).lstrip("\n") + "\n"


def _header(model: SymbolicModel, w: _Writer) -> None:
    p = model.problem
    w.heading(f"Problem {p.name}")
    if p.description:
        w.text(p.description)
    w.text(f"file: {p.source.path} (sha256 {p.source.sha256[:16]}..., {p.source.size} bytes)")
    fom, rom = p.fom, p.rom
    w.text(
        f"FOM: N = {len(fom.states)} states ({_names(fom.states)}), "
        f"M = {len(fom.inputs)} inputs ({_names(fom.inputs)})"
    )
    w.text(
        f"ROM: n = {len(rom.states)} states ({_names(rom.states)}), "
        f"m = {len(rom.inputs)} inputs ({_names(rom.inputs)})"
    )
    if p.parameters:
        w.text("parameters: " + ", ".join(f"{k} = {sp.sstr(v)}" for k, v in p.parameters))


def _declared(model: SymbolicModel, w: _Writer) -> None:
    p = model.problem
    w.heading("Declared model")
    w.math("F(x, u)", p.fom.dynamics)
    w.math("pi(x)", p.rom.state_projection)
    w.math("psi(x)", p.rom.control_projection)
    w.math("f(y)", p.rom.drift)
    w.math("g(y)", p.rom.actuation)


def _discrepancy(model: SymbolicModel, w: _Writer) -> None:
    d = model.discrepancy
    w.heading("Discrepancy d = (dpi/dx) F - f(pi) - g(pi) psi")
    w.math("dpi/dx", model.projection_jacobian)
    w.math("(dpi/dx) F(x, u)", model.projected_dynamics)
    w.math("d(x, u)", d.open_loop)
    w.text(f"verdict: {'EXACT ROM' if d.verdict.exact else 'NOT EXACT'} ({d.verdict.label})")
    w.text(d.verdict.reason)
    if d.verdict.witness:
        w.text("witness: " + ", ".join(f"{k} = {v:.6g}" for k, v in d.verdict.witness))
    if d.verdict.exact:
        w.text("delta = 0 is proved symbolically.")
    else:
        w.text("delta = sup ||d(x)|| over Omega_beta must be bounded (certify does this).")
        if d.closed_loop is not None and d.depends_on_input:
            w.math("d(x) = d(x, k(x, r, r_ff))", d.closed_loop)


def _lie(model: SymbolicModel, w: _Writer) -> None:
    p = model.problem
    w.heading("Safety constraints and Lie derivatives (eq. h-dot)")
    for item in model.constraints:
        _lie_item(item, w)
    if len(model.constraints) > 1:
        k = p.safety.combination.sharpness
        w.text(
            f"combined by log-sum-exp with sharpness k = {sp.sstr(k)}: "
            f"min_i h_i - {sp.sstr(model.undercut)} <= h <= min_i h_i "
            f"(undercut {float(model.undercut):.4g})"
        )
        _lie_item(model.barrier, w, "the combined barrier")
    s = p.safety
    w.math("kappa_d(y)", s.desired)
    tau = "" if s.filter.tau is None else f", tau = {sp.sstr(s.filter.tau)}"
    sigma = "omitted (term dropped)" if s.sigma is None else sp.sstr(s.sigma)
    w.text(
        f"filter: {s.filter.kind}{tau}; alpha = {sp.sstr(s.alpha)}, "
        f"epsilon = {sp.sstr(s.epsilon)}, sigma = {sigma}"
    )
    if s.sigma is None and not model.discrepancy.verdict.exact:
        w.text("WARNING: sigma is omitted but d = 0 is not proved: no certificate can be issued.")


def _lie_item(item: LieDerivatives, w: _Writer, title: str | None = None) -> None:
    w.text(f"{title or 'constraint ' + item.name}:")
    w.math("h(y)" if title else f"h_{item.name}(y)", item.h)
    w.math("grad h", item.gradient)
    w.math("L_f h", item.drift)
    w.math("L_g h", item.actuation)


def _interface(model: SymbolicModel, w: _Writer) -> None:
    p = model.problem
    i = p.interface
    w.heading("Interface and closed loop")
    w.text(f"reference r = kappa(pi(x)): {_names(i.reference)}")
    if i.feedforward:
        w.text(f"feed-forward r_ff = J_kappa(y)(f(y) + g(y) psi(x)): {_names(i.feedforward)}")
    if i.synthesis is not None and i.control is None:
        w.text(f"interface to be synthesized ({i.synthesis.method}): it does not apply (below)")
        return
    if i.black_box:
        w.text("black-box interface (a Python callable named on the command line)")
        if i.description:
            w.text(i.description)
        return
    w.math("k(x, r, r_ff)", i.control)
    w.math("F(x, k(x, r, r_ff))", model.closed_loop)


def _certificate(model: SymbolicModel, w: _Writer) -> None:
    c = model.problem.certificate
    w.heading("Certificate request")
    box = ", ".join(
        f"{s} in [{sp.sstr(lo)}, {sp.sstr(hi)}]"
        for s, lo, hi in zip(c.workspace.symbols, c.workspace.lower, c.workspace.upper, strict=True)
    )
    w.text(f"route: {c.route}; workspace Y: {box}; mu: {'auto' if c.mu is None else sp.sstr(c.mu)}")
    if c.error_coordinates:
        for e in c.error_coordinates:
            bound = sp.sstr(e.bound)
            w.text(f"error coordinate {e.symbol} = {sp.sstr(e.expr)}, |{e.symbol}| <= {bound}")
    start = model.problem.start
    if start.point is not None:
        w.text("start: x0 = (" + ", ".join(sp.sstr(v) for v in start.point) + ")")
    else:
        w.text("start box: " + ", ".join(f"[{sp.sstr(a)}, {sp.sstr(b)}]" for a, b in start.box))


def _names(symbols: tuple[sp.Symbol, ...]) -> str:
    return ", ".join(str(s) for s in symbols)


_SECTIONS: tuple[Callable[[SymbolicModel, _Writer], None], ...] = (
    _header,
    _declared,
    _discrepancy,
    _lie,
    _interface,
    _certificate,
)


def describe_filter(rom_filter, diagnostics, latex: bool = False) -> str:
    """Describe the ROM filter, its sampled ISSf margin and where the condition fails."""
    w = _Writer(latex)
    w.heading("ROM safety filter kappa (eq. issf-rom: a . kappa > b)")
    w.text(
        f"kind: {rom_filter.kind}"
        + ("" if rom_filter.tau is None else f", tau = {sp.sstr(rom_filter.tau)}")
        + ("" if rom_filter.smooth else " (Lipschitz, not C^1: for simulation, not certification)")
    )
    w.math("a(y) = L_g h", rom_filter.a)
    w.math("b(y)", rom_filter.b)
    w.text("kappa = kappa_d + phi(u) a^T with u = (b - a . kappa_d) / ||a||^2")
    safe = diagnostics.on_safe_set
    point = ", ".join(f"{v:.4g}" for v in safe.worst_point)
    w.text(
        f"sampled ISSf margin on the safe set {{h >= 0}}: worst a . kappa - b = "
        f"{safe.worst_margin:.4g} at y = ({point}) over {safe.samples} samples "
        f"({'holds' if safe.holds_sampled else 'FAILS'}; sampled evidence, not proof)"
    )
    bad = diagnostics.on_workspace.infeasible_points
    if bad:
        w.text("points of the workspace where the condition cannot hold (L_g h = 0, b >= 0):")
        for pt in bad:
            coords = ", ".join(f"{v:.4g}" for v in pt.point)
            w.text(f"  y = ({coords}): h = {pt.h:.4g}, b = {pt.b:.4g}; needs c < {-pt.h:.4g}")
    else:
        w.text("no point of the workspace with L_g h = 0 and b >= 0 was found (sampled)")
    for pt in diagnostics.on_workspace.degenerate_points:
        coords = ", ".join(f"{v:.4g}" for v in pt.point)
        w.text(f"  saddle y = ({coords}): L_g h = 0 with b = {pt.b:.4g} < 0, kappa = kappa_d there")
    return "\n".join(w.lines).lstrip("\n") + "\n"


def describe_synthesis(synthesized, refusal: str | None, latex: bool = False) -> str:
    """Describe a synthesized interface (method, law, exact gains) or why it was refused."""
    w = _Writer(latex)
    w.heading("Synthesized interface")
    if synthesized is None:
        w.text(f"the requested synthesis does not apply: {refusal}")
        return "\n".join(w.lines).lstrip("\n") + "\n"
    w.text(f"method: {synthesized.method}")
    w.math("k(x, r, r_ff)", synthesized.control)
    for name, gain in synthesized.gains.items():
        w.math(name, gain)
    for note in synthesized.notes:
        w.text(note)
    return "\n".join(w.lines).lstrip("\n") + "\n"
