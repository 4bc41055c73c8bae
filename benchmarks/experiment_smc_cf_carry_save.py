"""Timing experiment: can smc-cf reach 150 MHz in 4 cycles with carry-save arithmetic? (issue 7's missed target)

    .venv/bin/python benchmarks/experiment_smc_cf_carry_save.py [--seeds 1,2,3] [--placer static]
        [--out build/smc_cf_carry_save]

**Timing only.** The VHDL written here is a hand-structured prototype: it is *not* generated from the golden
model, not simulated and not part of the product. Its widths, shifts and constants are those of the default
export (6 joints, 4 signed digits per folded gain, inputs s26.24, sums at 13 fraction bits, outputs s18.10), and
its dataflow has the real law's shape, so its critical paths are those a carry-save pipeline would have.

The four stages (inputs registered on strobe, as in the generated designs). With e = q_d − q,
L = Kb·λ·e + (Kb/Ts)·Δe = (Kb·λ + Kb/Ts)·e − (Kb/Ts)·e_prev exactly, and likewise A (the Ka part) and L + A, so
each is a sum of signed powers of two of q_d and q (the digits of the realised gains' sum: 6–7 for the defaults)
plus one register P that holds the e_prev part (known one sample early; here a stand-in of the right width):

0. L, A, and L + A three times (P with no constant, with −τmax − 1, with +τmax) as trees of 3:2 compressors (LUT
   levels, no carry chain), three levels each, down to 4–6 vectors. The copies share every compressor before P.
1. Each down to 2 vectors (at most 3 levels), the L and A pairs once per constant they are compared with or
   offset by (L ± Ka, L ± Ka ∓ τmax, A ∓ Ka), one 3:2 level each.
2. Carry chains, all in parallel and each straight from a register pair: the candidates L + A, L + Ka, L − Ka and
   the eight saturation flags (A vs ±Ka; each candidate vs ±τmax), a flag being the sign of its chain.
3. The output select from the flags, into the output register.

Measured with this script (6 joints, 4 cycles): ``--placer static``: 168.6 / 156.3 / 161.4 MHz at nextpnr seeds
1/2/3, 16,418 LUT4, 7673 FF, 1539 CCU2C; nextpnr's default placer (heap), seed 1: 148.6 MHz. The same logic
written with the stage-1 constants inline (a different netlist order) gave 158.6 / 167.0 / 164.3 and 149.8 MHz:
placement alone moves Fmax by about ±5 %. Earlier drafts of the
structure (not kept), static placer unless said:
- L and A from each gain's digits separately (17 operands, 4 levels in stage 0), every constant added in stage 2:
  120.6 / 123.5 / 134.4 MHz with heap, 140.5 MHz (seed 1) static;
- L + A's candidate pair built a second time in another order (Yosys had shared its adder's A xor B with the
  flags, a LUT before their chains): 144.5 / 143.3 / 141.0 MHz;
- the gains' sums in signed digits (13 operands, 3 levels in stage 0), the L and A constants in stage 1:
  147.0 / 139.7 MHz (seeds 1/3); the critical path was then L + A (4 levels in stage 1), hence its own tree.

Prints LUT4, FF, CCU2C and Fmax per nextpnr seed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from armbench.hdl.synth import NEXTPNR_PLACERS

IN_FRAC, FRAC, WIDTH, IN_WIDTH, OUT_WIDTH, OUT_FRAC = 24, 13, 42, 26, 18, 10


class _Compressors:
    """3:2 compressors of one pipeline stage: each distinct (a, b, c) triple is built once and shared."""

    def __init__(self, prefix: str):
        self.prefix, self.code, self.names, self.memo = prefix, [], [], {}

    def reduce(self, ops: list[str], target: int, levels: int = 99) -> list[str]:
        """Compressor levels until ``target`` vectors are left or after ``levels`` levels; the vectors left."""
        cur = list(ops)
        while len(cur) > target and levels > 0:
            levels -= 1
            nxt = []
            while len(cur) >= 3 and len(cur) + len(nxt) > target:
                key = (cur.pop(0), cur.pop(0), cur.pop(0))
                if key not in self.memo:
                    s, c = f"{self.prefix}s{len(self.memo)}", f"{self.prefix}c{len(self.memo)}"
                    args = ", ".join(key)
                    self.code.append(f"        {s} := fa_s({args}); {c} := fa_c({args});")
                    self.names += [s, c]
                    self.memo[key] = [s, c]
                nxt += self.memo[key]
            cur = cur + nxt
        return cur


def prototype_vhdl(joints: int = 6) -> str:
    """The prototype entity ``smc_cf_csa`` for the PUMA 560 default gains."""
    from armbench.hdl.frontends import smc_cf
    from armbench.hdl.frontends.shift_add import signed_digits

    folded = smc_cf.folded_gains(gain_digits=4, joints=joints)
    g = smc_cf.smc_cf_gains(joints=joints)
    W, F, OW, OF = WIDTH, FRAC, OUT_WIDTH, OUT_FRAC
    decl, body = [], []
    for j in range(1, joints + 1):
        c = folded[j - 1]
        ka, lim = round(g["ka"][j - 1] * 2**F), round(g["limit"][j - 1] * 2**F)
        lim_out = round(g["limit"][j - 1] * 2**OF)

        def operands(digits, j=j):
            out = []
            for s, k in digits:
                out += [f"sh(qd{j}_r, {k})" if s > 0 else f"not sh(qd{j}_r, {k})",
                        f"not sh(q{j}_r, {k})" if s > 0 else f"sh(q{j}_r, {k})"]
            return out

        # L = Kb·λ·e + (Kb/Ts)·(e − e_prev) = (Kb·λ + Kb/Ts)·(q_d − q) − (Kb/Ts)·e_prev, exactly: the realised gains'
        # sum in signed digits (6 for the defaults) applies to q_d and q, the e_prev part is one register
        # (and L + A, the unsaturated candidate, as its own tree with the four gains' sum: one tree level less than
        # adding the L and A trees' outputs)
        sums = (c["kb_lam"] + c["kb_ts"], c["ka_lam_phi"] + c["ka_phi_ts"],
                c["kb_lam"] + c["kb_ts"] + c["ka_lam_phi"] + c["ka_phi_ts"])
        l_digits, a_digits, t_digits = (signed_digits(v, 16) for v in sums)
        for v, digits in zip(sums, (l_digits, a_digits, t_digits), strict=True):
            if sum(s * 2.0**k for s, k in digits) != v:
                raise ValueError(f"joint {j}: {v} has no exact 16-digit form")
        st0, st1 = _Compressors("z"), _Compressors("y")
        l1 = st0.reduce(operands(l_digits) + [f"pl{j}"], 4, levels=3)
        a1 = st0.reduce(operands(a_digits) + [f"pa{j}"], 4, levels=3)
        # L + A, L + A − τmax − 1 and L + A + τmax: one tree with the constant in its e_prev register (only the
        # compressors after it are new), so that the two flags need no constant later
        t1 = st0.reduce(operands(t_digits) + [f"pt{j}"], 4, levels=3)
        t1h = st0.reduce(operands(t_digits) + [f"pth{j}"], 4, levels=3)
        t1l = st0.reduce(operands(t_digits) + [f"ptl{j}"], 4, levels=3)
        l2 = st1.reduce([f"l1_{j}({i})" for i in range(len(l1))], 2)
        a2 = st1.reduce([f"a1_{j}({i})" for i in range(len(a1))], 2)
        u2, th, tl = (st1.reduce([f"{n}_{j}({i})" for i in range(len(t1))], 2) for n in ("t1", "t1h", "t1l"))
        # L and A once per constant they are offset by (the candidates L ± Ka) or compared with (the flags), one
        # more 3:2 level, so that every stage-2 chain reads a register pair
        pairs = {name: st1.reduce(src + [f"cnst({k})"], 2) for name, (src, k) in {
            "tb": (l2, ka), "tc": (l2, -ka), "f0": (a2, -ka - 1), "f1": (a2, ka), "f4": (l2, ka - lim - 1),
            "f5": (l2, ka + lim), "f6": (l2, -ka - lim - 1), "f7": (l2, -ka + lim)}.items()}
        decl += [f"  signal qd{j}_r, q{j}_r, e{j}_r : signed({IN_WIDTH} downto 0);",
                 f"  signal pl{j}, pa{j}, pt{j}, pth{j}, ptl{j} : v_t;",
                 f"  signal l1_{j} : vs_t(0 to {len(l1) - 1});",
                 f"  signal a1_{j} : vs_t(0 to {len(a1) - 1});",
                 f"  signal t1_{j}, t1h_{j}, t1l_{j} : vs_t(0 to {len(t1) - 1});",
                 f"  signal th_{j}, tl_{j}, u2_{j} : vs_t(0 to 1);",
                 f"  signal ptb_{j}, ptc_{j}, pf0_{j}, pf1_{j}, pf4_{j}, pf5_{j}, pf6_{j}, pf7_{j} : vs_t(0 to 1);",
                 f"  signal ta_{j}, tb_{j}, tc_{j} : signed({OW - 1} downto 0);",
                 f"  signal fl{j} : std_logic_vector(0 to 7);"]
        body += [f"  joint{j} : process (clk)"]
        body += [f"    variable {v} : v_t;" for v in st0.names + st1.names]
        body += [f"    variable x : signed({W} downto 0);", "  begin", "    if rising_edge(clk) then",
                 f"      if strobe = '1' then qd{j}_r <= resize(q_d{j}, {IN_WIDTH + 1}); "
                 f"q{j}_r <= resize(q{j}, {IN_WIDTH + 1}); end if;",
                 "      if vpipe(3) = '1' then  -- the next sample's e_prev terms (stand-ins of the right width)",
                 f"        e{j}_r <= qd{j}_r - q{j}_r;",
                 *(f"        {name}{j} <= std_logic_vector(resize(shift_right(e{j}_r, {sh}), {W}) "
                   f"+ to_signed({k}, {W}));"
                   for name, sh, k in (("pl", 9, 2 * len(l_digits)), ("pa", 7, 2 * len(a_digits)),
                                       ("pt", 7, 2 * len(t_digits)), ("pth", 7, 2 * len(t_digits) - lim - 1),
                                       ("ptl", 7, 2 * len(t_digits) + lim))),
                 "      end if;", "      -- stage 0"]
        body += st0.code + [f"        {n}_{j}({i}) <= {v};" for n, vs in (("l1", l1), ("a1", a1), ("t1", t1),
                                                                           ("t1h", t1h), ("t1l", t1l))
                            for i, v in enumerate(vs)]
        body += ["      -- stage 1"]
        body += st1.code + [f"        {n}_{j}({i}) <= {v};" for n, vs in (("th", th), ("tl", tl), ("u2", u2),
                                                                           *((f"p{k}", v) for k, v in pairs.items()))
                            for i, v in enumerate(vs)]
        body += ["      -- stage 2: candidates and flags, every chain in parallel",
                 f"        x := add(u2_{j}(0), u2_{j}(1)); ta_{j} <= x({F - OF + OW - 1} downto {F - OF});"]
        for name in ("tb", "tc"):
            body.append(f"        x := add(p{name}_{j}(0), p{name}_{j}(1)); {name}_{j} <= x({F - OF + OW - 1} downto "
                        f"{F - OF});")
        # flag i: x + k ≥ 0 negated for "hi" flags (x > bound), x + k < 0 for "lo" ones; every pair holds its k
        for i in range(8):
            pair = {2: "th", 3: "tl"}.get(i, f"pf{i}")
            body.append(f"        x := add({pair}_{j}(0), {pair}_{j}(1));")
            body.append(f"        fl{j}({i}) <= {'not ' if i % 2 == 0 else ''}x({W});")

        def select(v, hi, lo, j=j, lim_out=lim_out):
            return (f"if fl{j}({hi}) = '1' then tau{j} <= to_signed({lim_out}, {OW}); elsif fl{j}({lo}) = '1' then "
                    f"tau{j} <= to_signed({-lim_out}, {OW}); else tau{j} <= {v}_{j}; end if;")

        body += ["      -- stage 3: the output select", "      if vpipe(3) = '1' then",
                 f"        if fl{j}(0) = '1' then {select('tb', 4, 5)}",
                 f"        elsif fl{j}(1) = '1' then {select('tc', 6, 7)}",
                 f"        else {select('ta', 2, 3)} end if;", "      end if;", "    end if;", "  end process;"]
    ports = ([f"    q_d{j}, q{j} : in signed({IN_WIDTH - 1} downto 0)" for j in range(1, joints + 1)]
             + [f"    tau{j} : out signed({OW - 1} downto 0)" for j in range(1, joints + 1)])
    head = ("-- Timing prototype of smc-cf in carry-save form (benchmarks/experiment_smc_cf_carry_save.py): "
            "not verified.\nlibrary ieee;\nuse ieee.std_logic_1164.all;\nuse ieee.numeric_std.all;\n\n"
            "entity smc_cf_csa is\n  port (\n    clk, rst, strobe : in std_logic;\n    valid : out std_logic;\n"
            + ";\n".join(ports) + "\n  );\nend entity;\n")
    arch = f"""
architecture rtl of smc_cf_csa is
  subtype v_t is std_logic_vector({W - 1} downto 0);
  type vs_t is array (natural range <>) of v_t;
  function fa_s(a, b, c : v_t) return v_t is begin return a xor b xor c; end function;
  function fa_c(a, b, c : v_t) return v_t is
    variable m : v_t;
  begin
    m := (a and b) or (a and c) or (b and c);
    return m({W - 2} downto 0) & '0';
  end function;
  function sh(x : signed; k : integer) return v_t is  -- x (frac {IN_FRAC}) * 2^k at frac {F}, floor
  begin
    if {IN_FRAC - F} - k >= 0 then
      return std_logic_vector(resize(shift_right(x, {IN_FRAC - F} - k), {W}));
    end if;
    return std_logic_vector(shift_left(resize(x, {W}), k - {IN_FRAC - F}));
  end function;
  function cnst(v : integer) return v_t is begin return std_logic_vector(to_signed(v, {W})); end function;
  function add(a, b : v_t) return signed is
  begin
    return resize(signed(a), {W + 1}) + resize(signed(b), {W + 1});
  end function;
  signal vpipe : std_logic_vector(3 downto 0) := (others => '0');
"""
    begin = """begin
  pipe : process (clk)
  begin
    if rising_edge(clk) then
      if rst = '1' then vpipe <= (others => '0'); else vpipe <= vpipe(2 downto 0) & strobe; end if;
    end if;
  end process;
  valid <= vpipe(3);
"""
    return head + arch + "\n".join(decl) + "\n" + begin + "\n".join(body) + "\nend architecture;\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", default="1,2,3", help="nextpnr seeds (default 1,2,3)")
    ap.add_argument("--placer", default=None, choices=NEXTPNR_PLACERS,
                    help="nextpnr placer (default: nextpnr's own, heap)")
    ap.add_argument("--out", default="build/smc_cf_carry_save")
    args = ap.parse_args()
    from armbench.hdl.synth import synthesise

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "smc_cf_csa.vhd"
    path.write_text(prototype_vhdl(), encoding="utf-8")
    print(f"wrote {path} (4 stages: strobe edge to valid = 4 cycles)")
    for seed in (int(s) for s in args.seeds.split(",")):
        r = synthesise([path], "smc_cf_csa", out / f"seed{seed}", target_mhz=150.0, nodsp=True, seed=seed,
                        placer=args.placer)
        print(f"seed {seed}: LUT4 {r.luts}, FF {r.flip_flops}, CCU2C {r.cells.get('CCU2C', 0)}, "
              f"Fmax {r.fmax_mhz:.1f} MHz, 4 cycles = {4000.0 / r.fmax_mhz:.1f} ns", flush=True)


if __name__ == "__main__":
    main()
