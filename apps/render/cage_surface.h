// The drawable surface of a body without a render mesh: the boundary of its cage's grid
// cells (the faces of filled cells that no other filled cell shares, or the cells of a flat
// sheet), refined once by Catmull-Clark subdivision so it reads as a smooth solid. Built once
// from the rest particles; each frame maps the current particles onto it. No OpenGL.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "pbdeform/settings.h"

namespace pbdeform::render {

class CageSurface {
public:
    // nullopt when the particles are not on a grid with at least one cell (a chain, loose
    // particles): such a body is drawn as particles and links. A solid's surface is pushed
    // out by the particles' contact radius, so it touches what the particles touch.
    static std::optional<CageSurface> build(const Cage& cage, float radius);

    // The refined surface for the particles `x` (the body's own order) and a per-particle
    // value (link strain) carried along to the refined vertices. `intact` (one entry per
    // cage link, empty: all) drops faces whose edges broke.
    void update(std::span<const Vec3> x, std::span<const float> particle_values, const std::vector<bool>& intact);

    std::span<const Vec3> positions() const { return pos_; }
    std::span<const Vec3> normals() const { return nrm_; }
    std::span<const float> values() const { return val_; }
    std::span<const std::uint32_t> indices() const { return tri_; }
    std::size_t quad_count() const { return quads_.size(); }
    // Whether the last update drew a face at this particle (false: torn loose, draw it as a dot).
    bool covers(std::size_t particle) const { return particle < covered_.size() && covered_[particle]; }

private:
    // One weighted sum of coarse vertices (surface particles) per refined vertex.
    struct Stencil {
        std::uint32_t begin, end;  // into terms_
    };
    struct Term {
        std::uint32_t particle;
        float weight;
    };
    std::vector<std::array<std::uint32_t, 4>> quads_;      // particle indices, outward
    std::vector<std::array<std::int32_t, 4>> quad_links_;  // cage link of each edge, -1: none
    std::vector<Stencil> stencils_;
    std::vector<Term> terms_;
    std::vector<std::array<std::uint32_t, 4>> fine_quads_;  // refined vertex indices
    std::vector<std::uint32_t> fine_parent_;                // the coarse quad of each fine quad
    std::vector<Vec3> pos_, nrm_;
    std::vector<float> val_;
    std::vector<std::uint32_t> tri_;
    std::vector<char> covered_;
    float offset_ = 0;
};

}  // namespace pbdeform::render
