# Sourced by .ci/same-frames and .ci/compare-builds: variants of the reference dam break
# (scenes/dam_break.toml), each a set of GNU sed expressions, for the code paths that the shipped
# scenes leave out. `variant REPO DIR NAME` writes DIR/NAME.toml and fails when the result no
# longer differs from the reference scene, so that a changed reference cannot silently turn a
# variant into a second copy of it.

# The variants' names, in the order the scripts run them.
VARIANTS="v_dfsph v_micropolar v_confinement v_xsph v_sum_every_step v_potential v_potential_every_step v_plain"

variant_expressions() {
    case $1 in
        v_dfsph) echo 's/^\[solver\]$/[solver]\nkind = "dfsph"/' ;;
        v_micropolar) echo 's/^model = "rankine"$/model = "micropolar"/' ;;
        v_confinement) echo 's/^model = "rankine"$/model = "vorticity_confinement"/' ;;
        v_xsph) echo 's/^model = "artificial"$/model = "xsph"/; s/^coefficient = 0.01$/coefficient = 0.05/' ;;
        v_sum_every_step) echo 's/^beta = 0.6$/beta = 0.6\ninterval = 1/' ;;
        v_potential) echo 's/^beta = 0.6$/beta = 0.6\ninduction = "potential"/' ;;
        v_potential_every_step) echo 's/^beta = 0.6$/beta = 0.6\ninduction = "potential"\ninterval = 1/' ;;
        v_plain) echo 's/^model = "rankine"$/model = "none"/' ;;
        *) return 1 ;;
    esac
}

variant() {
    local repo=$1 dir=$2 name=$3 expressions
    if ! expressions=$(variant_expressions "$name"); then
        echo "unknown variant $name (known: $VARIANTS)" >&2
        return 2
    fi
    sed -e "$expressions" "$repo/scenes/dam_break.toml" >"$dir/$name.toml"
    if cmp -s "$repo/scenes/dam_break.toml" "$dir/$name.toml"; then
        echo "the variant $name no longer changes scenes/dam_break.toml; update .ci/lib/variants.sh" >&2
        return 2
    fi
}
