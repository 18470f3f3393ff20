// Physical materials: what an object is made of, turned into the constraints that realise it at
// a solver budget (substeps per frame). See docs/tuning.md for the presets and the reasoning.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "pbdeform/settings.h"

namespace pbdeform {

struct Material {
    std::string preset{};          // the preset it started from, or empty
    float density = 0;           // kg/m^3, > 0
    float youngs_modulus = 0;    // Pa, > 0
    float poisson = 0.3f;        // (-1, 0.5); shape matching realises about 0 whatever is asked
    float yield_stress = 0;      // Pa; 0: elastic (springs back from any load)
    float break_strain = 0;      // 0: never breaks
};

// steel, aluminium, wood, plastic, rubber, foam (their numbers in docs/tuning.md); nullopt for
// any other name.
std::optional<Material> material_preset(std::string_view name);
std::vector<std::string> material_preset_names();

// The budget a material is realised for: the frame length and substeps of the solver.
struct MaterialBudget {
    float dt = 1.0f / 60;
    int substeps = 10;
};

// What realise_material chose.
struct MaterialReport {
    float mass = 0;                  // kg: density x volume
    float spacing = 0;               // m: the cage's particle spacing used
    float frequency = 0;             // rad/s of the clusters' pull
    float effective_modulus = 0;     // Pa the body behaves with (= E unless the budget caps it)
    bool capped = false;             // E is stiffer than the budget resolves
    float yield_strain = 0;          // cluster strain where plastic flow starts (0: elastic)
    float rest_sag = 0;              // m: the offset from its clusters' fit a particle holds under 1 g
    // One line for `validate` (names the body).
    std::string summary(const std::string& body) const;
};

// Throws std::invalid_argument (naming what is wrong) for a material out of range.
void validate_material(const Material& m);

// Sets body.mass from density x volume (m^3, the shape's enclosed volume), clears the cage's
// per-particle masses, and chooses the body's constraints: shape-matching clusters fitted to the
// cage (ShapeMatchingSettings::fitted, four spacings apart) pulling at the frequency that gives
// Young's modulus, capped where the budget cannot resolve it; plastic flow of the clusters from
// the yield stress; the cage's links kept as a soft net (compliance-dominated, so the same at
// every substep count) that carries the break strain. `spacing` is the cage's particle spacing.
MaterialReport realise_material(BodySettings& body, const Material& m, double volume, float spacing,
                                const MaterialBudget& budget = {});

}  // namespace pbdeform
