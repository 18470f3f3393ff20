#include "pbdeform/material.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace pbdeform {

namespace {

struct Preset {
    const char* name;
    Material m;
};

// Handbook values at room temperature; yield in compression where the material is loaded so in
// an impact (wood), absent where the material springs back (rubber, flexible foam).
const std::array<Preset, 6> kPresets{{
    {"steel", {"steel", 7850, 200e9f, 0.30f, 250e6f, 0}},        // mild (structural) steel
    {"aluminium", {"aluminium", 2700, 69e9f, 0.33f, 110e6f, 0}},  // a wrought sheet alloy (5xxx)
    {"wood", {"wood", 600, 11e9f, 0.30f, 40e6f, 0}},             // a softwood along the grain
    {"plastic", {"plastic", 1050, 2.3e9f, 0.35f, 40e6f, 0}},     // ABS
    {"rubber", {"rubber", 1100, 3e6f, 0.49f, 0, 0}},             // soft natural rubber
    {"foam", {"foam", 50, 1e5f, 0.30f, 0, 0}},                   // firm polyurethane foam
}};

// Fitted clusters four spacings apart (5 x 5 x 5 points on a lattice, neighbours sharing a layer):
// twice the stiffness of two spacings at the same pull, at half the members per particle.
// Their modulus at a pull omega is E = kKappa rho omega^2 s^2 (s the spacing), measured on a bar
// hanging under its own weight (tests/test_material.cpp; 0.57 at two spacings).
constexpr double kClusterSpacings = 2;
constexpr double kKappa = 2.43;
constexpr double kCoarseSpacings = 12;
constexpr double kCoarsePull = 0.5;
constexpr float kDampingRatio = 0.4f;
// The stiffest pull realised: omega h <= kCap at h = max(substep, kReferenceSubstep), the
// explicit spring's pull per substep then at most kCap^2 = 1/4. Capping at a fixed reference keeps
// a stiff material the same at 10 or 40 substeps; fewer substeps than the reference cap it at
// their own length. At omega h = 1 the pull is the whole way each substep and an impact's dent
// follows the contact's step instead of the material (measured: 1 -> 4 iterations took a dent
// from 13 mm to 0); at 0.5 dents agree within about 20% from 10 to 40 substeps and 1 to 4
// iterations.
constexpr double kCap = 0.5;
constexpr double kReferenceSubstep = 1.0 / 600;
// The links' compliance as a multiple of h^2 / m at the capped substep: 13 times the stiffest that
// one sweep converges for (alpha / h^2 = 15 w), so they are compliance-dominated (the same at
// every substep count), a net whose pull (about 1/200 of a link's strain a substep) is small
// beside the clusters'.
constexpr double kLinkSoftness = 200;
// The 26-neighbour net's modulus over k / s (k a link's stiffness), measured on the hanging bar.
constexpr double kLinkModulus = 4.0;
constexpr float kMaxPlastic = 1.0f;
// Between 0 (yield at the material's strain: a capped body flows under its own weight) and 1
// (yield at its stress: a capped body never dents), 0.5 would hold the material's elastic energy
// per volume at yield, sigma_y^2 / (2 E), which leaves solid metal practically undentable by a
// thrown ball, as it really is. 0.3 dents aluminium visibly from a 4 kg ball at 5 m/s and keeps a
// 1 m aluminium column free of creep under its weight (tests/test_material.cpp).
constexpr double kYieldExponent = 0.4;

[[noreturn]] void bad(const std::string& what) { throw std::invalid_argument("material: " + what); }

std::string g3(double v) {
    char b[32];
    std::snprintf(b, sizeof b, "%.3g", v);
    return b;
}

}  // namespace

std::optional<Material> material_preset(std::string_view name) {
    for (const Preset& p : kPresets)
        if (name == p.name) return p.m;
    return std::nullopt;
}

std::vector<std::string> material_preset_names() {
    std::vector<std::string> out;
    for (const Preset& p : kPresets) out.emplace_back(p.name);
    return out;
}

void validate_material(const Material& m) {
    if (!(m.density > 0) || !std::isfinite(m.density)) bad("density must be a finite number of kg/m^3 > 0");
    if (!(m.youngs_modulus > 0) || !std::isfinite(m.youngs_modulus)) bad("Young's modulus must be a finite number of Pa > 0");
    if (!(m.poisson > -1 && m.poisson < 0.5f)) bad("Poisson's ratio must be in (-1, 0.5)");
    if (!(m.yield_stress >= 0) || !std::isfinite(m.yield_stress)) bad("yield stress must be a finite number of Pa >= 0");
    if (!(m.break_strain >= 0) || !std::isfinite(m.break_strain)) bad("break strain must be a finite number >= 0");
}

std::string MaterialReport::summary(const std::string& body) const {
    std::string s = "body '" + body + "': material realised by shape-matching clusters at " + g3(frequency) +
                    " rad/s, mass " + g3(mass) + " kg, ";
    if (capped)
        s += "stiffer than the budget resolves at spacing " + g3(spacing) + " m: behaves with E = " + g3(effective_modulus) +
             " Pa, as stiff as the budget allows (rigid to the eye: " + g3(rest_sag * 1e3) + " mm sag per cluster under 1 g)";
    else
        s += "E = " + g3(effective_modulus) + " Pa resolved";
    if (yield_strain > 0) s += ", plastic beyond a cluster strain of " + g3(yield_strain);
    else s += ", elastic";
    return s;
}

MaterialReport realise_material(BodySettings& b, const Material& m, double volume, float spacing, const MaterialBudget& budget) {
    validate_material(m);
    if (!(volume > 0) || !std::isfinite(volume)) bad("the body's volume must be > 0 to give it a mass, found " + g3(volume) + " m^3");
    if (!(spacing > 0) || !std::isfinite(spacing)) bad("the cage's spacing must be > 0");
    if (!(budget.dt > 0) || budget.substeps < 1) bad("the budget needs dt > 0 and substeps >= 1");
    if (b.cage.positions.empty()) bad("the body has no particles");
    MaterialReport r;
    const double rho = m.density, s = spacing, E = m.youngs_modulus;
    const double mass = rho * volume;
    if (!(mass < 3e38)) bad("density x volume overflows: " + g3(mass) + " kg");
    r.mass = float(mass);
    r.spacing = spacing;
    b.mass = r.mass;
    b.cage.masses.clear();

    const double h = double(budget.dt) / budget.substeps;
    const double h_cap = std::max(h, kReferenceSubstep);
    // The links' share of the modulus, kLinkModulus k / s with k = 1 / compliance; softened so it
    // stays within a tenth of E.
    const double particle_mass = mass / double(b.cage.positions.size());
    double softness = kLinkSoftness;
    if (!b.cage.links.empty()) softness = std::max(softness, kLinkModulus * particle_mass / (h_cap * h_cap * s * 0.1 * E));
    const double e_links = b.cage.links.empty() ? 0.0 : kLinkModulus * particle_mass / (softness * h_cap * h_cap * s);
    const double omega_e = std::sqrt((E - e_links) / (kKappa * rho * s * s));
    const double omega_cap = kCap / h_cap;
    const double omega = std::min(omega_e, omega_cap);
    r.capped = omega_e > omega_cap;
    r.frequency = float(omega);
    r.effective_modulus = float(kKappa * rho * omega * omega * s * s + e_links);
    r.rest_sag = float(9.81 / (omega * omega));

    ShapeMatchingSettings& sm = b.shape_matching;
    sm = {};
    sm.enabled = true;
    sm.fitted = true;
    sm.cluster_size = float(kClusterSpacings) * spacing;
    sm.frequency = r.frequency;
    sm.damping_ratio = kDampingRatio;
    if (kCoarseSpacings > 0) {
        sm.coarse_size = float(kCoarseSpacings) * spacing;
        sm.coarse_frequency = float(kCoarsePull * omega);
    }
    if (m.yield_stress > 0) {
        // Resolved: the material's own yield strain. Capped: the body is softer than the material
        // by k = E / E_eff, so the same load strains it k times more; its yield strain is raised
        // by k^kYieldExponent (docs/tuning.md).
        const double y = r.capped ? m.yield_stress / E * std::pow(E / r.effective_modulus, kYieldExponent) : m.yield_stress / E;
        r.yield_strain = float(y);
        sm.plastic = {.enabled = true, .yield = r.yield_strain, .max = kMaxPlastic, .creep = 0};
        sm.free_plastic = true;
    }
    b.link_compliance = b.cage.links.empty() ? 0.0f : float(softness * h_cap * h_cap / particle_mass);
    b.plastic = {};
    b.break_strain = m.break_strain;
    b.tets = {};
    b.cage.tets.clear();
    return r;
}

}  // namespace pbdeform
