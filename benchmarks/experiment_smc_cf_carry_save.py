"""Timing experiment: can smc-cf reach 150 MHz in 4 cycles with carry-save arithmetic? (issue 7's missed target)

    .venv/bin/python benchmarks/experiment_smc_cf_carry_save.py [--seeds 1,2,3] [--out build/smc_cf_carry_save]

**Timing only.** The VHDL written here is a hand-structured prototype: it is *not* generated from the golden
model, not simulated and not part of the product. Its widths, shifts and constants are those of the default
export (6 joints, 4 signed digits per folded gain, inputs s26.24, sums at 13 fraction bits, outputs s18.10), and
its dataflow has the real law's shape, so its critical paths are those a carry-save pipeline would have.

The four stages (inputs registered on strobe, as in the generated designs):

0. L = Σ ±2^k q_d ∓ 2^k q + P_L and A (same with the Ka digits): 17 operands each, reduced by 3:2 compressors
   (LUT levels, no carry chain) to 4 vectors. P_L, P_A stand for the e_prev terms, which are known one sample
   early.
1. 4 → 2 vectors for L and A, and L + A (8 → 2) for the unsaturated candidate.
2. Carry chains, all in parallel: the candidates L + A, L + Ka, L − Ka and the eight saturation flags
   (A vs ±Ka, each candidate vs ±τmax), each flag a 3:2 level with its constant and one chain.
3. The output select from the flags, into the output register.

Prints LUT4, FF, CCU2C and Fmax per nextpnr seed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

IN_FRAC, FRAC, WIDTH, IN_WIDTH, OUT_WIDTH, OUT_FRAC = 24, 13, 42, 26, 18, 10


def _reduce(ops: list[str], target: int, name: str) -> tuple[list[str], list[str], list[str]]:
    """3:2 compressors until ``target`` vectors are left: (code lines, remaining vectors, variable names)."""
    code, names, cur, n = [], [], list(ops), 0
    while len(cur) > target:
        nxt = []
        while len(cur) >= 3 and len(cur) + len(nxt) > target:
            a, b, c = cur.pop(0), cur.pop(0), cur.pop(0)
            code.append(f"        {name}s{n} := fa_s({a}, {b}, {c}); {name}c{n} := fa_c({a}, {b}, {c});")
            names += [f"{name}s{n}", f"{name}c{n}"]
            nxt += [f"{name}s{n}", f"{name}c{n}"]
            n += 1
        cur = cur + nxt
    return code, cur, names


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

        l_digits = signed_digits(c["kb_lam"], 4) + signed_digits(c["kb_ts"], 4)
        a_digits = signed_digits(c["ka_lam_phi"], 4) + signed_digits(c["ka_phi_ts"], 4)
        s0_l, l1, v0 = _reduce(operands(l_digits) + [f"pl{j}"], 4, "ls")
        s0_a, a1, v1 = _reduce(operands(a_digits) + [f"pa{j}"], 4, "as")
        s1_l, l2, v2 = _reduce([f"l1_{j}({i})" for i in range(4)], 2, "lt")
        s1_a, a2, v3 = _reduce([f"a1_{j}({i})" for i in range(4)], 2, "at")
        s1_t, t2, v4 = _reduce(l2 + a2, 2, "tt")
        decl += [f"  signal qd{j}_r, q{j}_r, e{j}_r : signed({IN_WIDTH} downto 0);",
                 f"  signal pl{j}, pa{j} : v_t;",
                 f"  signal l1_{j}, a1_{j} : vs_t(0 to 3);",
                 f"  signal l2_{j}, a2_{j}, t2_{j} : vs_t(0 to 1);",
                 f"  signal ta_{j}, tb_{j}, tc_{j} : signed({OW - 1} downto 0);",
                 f"  signal fl{j} : std_logic_vector(0 to 7);"]
        body += [f"  joint{j} : process (clk)"]
        body += [f"    variable {v} : v_t;" for v in v0 + v1 + v2 + v3 + v4]
        body += [f"    variable x : signed({W} downto 0);", "  begin", "    if rising_edge(clk) then",
                 f"      if strobe = '1' then qd{j}_r <= resize(q_d{j}, {IN_WIDTH + 1}); "
                 f"q{j}_r <= resize(q{j}, {IN_WIDTH + 1}); end if;",
                 "      if vpipe(3) = '1' then  -- the next sample's e_prev terms (stand-ins of the right width)",
                 f"        e{j}_r <= qd{j}_r - q{j}_r;",
                 f"        pl{j} <= std_logic_vector(resize(shift_right(e{j}_r, 9), {W}) + {2 * len(l_digits)});",
                 f"        pa{j} <= std_logic_vector(resize(shift_right(e{j}_r, 7), {W}) + {2 * len(a_digits)});",
                 "      end if;", "      -- stage 0"]
        body += s0_l + s0_a + [f"        l1_{j}({i}) <= {v};" for i, v in enumerate(l1)]
        body += [f"        a1_{j}({i}) <= {v};" for i, v in enumerate(a1)] + ["      -- stage 1"]
        body += s1_l + s1_a + s1_t + [f"        {n}_{j}({i}) <= {v};" for n, vs in (("l2", l2), ("a2", a2), ("t2", t2))
                                      for i, v in enumerate(vs)]
        body += ["      -- stage 2: candidates and flags, every chain in parallel",
                 f"        x := add(t2_{j}(0), t2_{j}(1)); ta_{j} <= x({F - OF + OW - 1} downto {F - OF});"]
        for name, k in (("tb", ka), ("tc", -ka)):
            body.append(f"        x := add(fa_s(l2_{j}(0), l2_{j}(1), cnst({k})), fa_c(l2_{j}(0), l2_{j}(1), "
                        f"cnst({k}))); {name}_{j} <= x({F - OF + OW - 1} downto {F - OF});")
        # flag i: x + k > 0 for "hi" (x > bound) flags, x + k < 0 for "lo" ones
        flags = [("a2", -ka - 1, True), ("a2", ka, False), ("t2", -lim - 1, True), ("t2", lim, False),
                 ("l2", ka - lim - 1, True), ("l2", ka + lim, False), ("l2", -ka - lim - 1, True),
                 ("l2", -ka + lim, False)]
        for i, (src, k, hi) in enumerate(flags):
            body += [f"        x := add(fa_s({src}_{j}(0), {src}_{j}(1), cnst({k})), fa_c({src}_{j}(0), "
                     f"{src}_{j}(1), cnst({k})));",
                     f"        fl{j}({i}) <= {'not ' if hi else ''}x({W});"]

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
    ap.add_argument("--out", default="build/smc_cf_carry_save")
    args = ap.parse_args()
    from armbench.hdl.synth import synthesise

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "smc_cf_csa.vhd"
    path.write_text(prototype_vhdl(), encoding="utf-8")
    print(f"wrote {path} (4 stages: strobe edge to valid = 4 cycles)")
    for seed in (int(s) for s in args.seeds.split(",")):
        r = synthesise([path], "smc_cf_csa", out / f"seed{seed}", target_mhz=150.0, nodsp=True, seed=seed)
        print(f"seed {seed}: LUT4 {r.luts}, FF {r.flip_flops}, CCU2C {r.cells.get('CCU2C', 0)}, "
              f"Fmax {r.fmax_mhz:.1f} MHz, 4 cycles = {4000.0 / r.fmax_mhz:.1f} ns", flush=True)


if __name__ == "__main__":
    main()
