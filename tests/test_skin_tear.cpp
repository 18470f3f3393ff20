// Tearing skins and pieces: a body that breaks in two ends as two render pieces each bound to
// its own particles, no triangle stretched across a crack, an untorn skin bit for bit the plain
// one, no allocation once the pieces are found, pieces-created events.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <numeric>
#include <set>
#include <vector>

#include "alloc_counter.h"
#include "pbdeform/cage.h"
#include "pbdeform/mesh.h"
#include "pbdeform/pieces.h"
#include "pbdeform/scene.h"
#include "pbdeform/skin.h"
#include "pbdeform/world.h"
#include "test_util.h"

namespace {

using namespace pbdeform;

// A rounded box mesh filling [lo, hi] (its rounded edges inside the box), with triangles of
// about a quarter of the edge radius.
Mesh box_mesh(Vec3 lo, Vec3 hi, int segments = 4) {
    const Vec3 half = (hi - lo) * 0.5f, centre = (hi + lo) * 0.5f;
    Mesh m = make_rounded_box(half, 0.5f * std::min({half.x, half.y, half.z}), segments);
    for (Vec3& p : m.positions) p = p + centre;
    return m;
}

// Components of the render mesh: vertices joined by triangles, and seam vertices (one rest
// position, split for their uvs) that sit at the same place now; -1 for unused vertices.
std::vector<int> render_components(const Skin& skin, const Mesh& rest, int& count) {
    const auto& idx = skin.mesh().indices;
    std::vector<std::uint32_t> parent(skin.vertex_count());
    std::iota(parent.begin(), parent.end(), 0u);
    const auto root = [&](std::uint32_t v) {
        while (parent[v] != v) v = parent[v] = parent[parent[v]];
        return v;
    };
    for (std::size_t t = 0; t + 2 < idx.size(); t += 3) {
        parent[root(idx[t])] = root(idx[t + 1]);
        parent[root(idx[t + 1])] = root(idx[t + 2]);
    }
    std::vector<std::uint32_t> by_place(skin.vertex_count());
    std::iota(by_place.begin(), by_place.end(), 0u);
    const auto key = [&](std::uint32_t v) {
        const Vec3 r = rest.positions[skin.copy_source(v)], x = skin.positions()[v];
        return std::array<float, 6>{r.x, r.y, r.z, x.x, x.y, x.z};
    };
    std::sort(by_place.begin(), by_place.end(), [&](std::uint32_t a, std::uint32_t b) { return key(a) < key(b); });
    for (std::size_t i = 1; i < by_place.size(); ++i)
        if (key(by_place[i]) == key(by_place[i - 1])) parent[root(by_place[i])] = root(by_place[i - 1]);
    std::vector<char> used(skin.vertex_count(), 0);
    for (std::uint32_t i : idx) used[i] = 1;
    std::vector<int> label(skin.vertex_count(), -1), of_root(skin.vertex_count(), -1);
    count = 0;
    for (std::uint32_t v = 0; v < skin.vertex_count(); ++v) {
        if (!used[v]) continue;
        const std::uint32_t r = root(v);
        if (of_root[r] < 0) of_root[r] = count++;
        label[v] = of_root[r];
    }
    for (std::uint32_t v = 0; v < skin.vertex_count(); ++v)
        if (!used[v] && of_root[root(v)] >= 0) label[v] = of_root[root(v)];
    return label;
}

// Each render component's particle pieces (of influences with weight): one each when the
// skin is torn cleanly.
std::vector<std::set<std::uint32_t>> pieces_of_components(const Skin& skin, const Mesh& rest) {
    int count = 0;
    const auto label = render_components(skin, rest, count);
    std::vector<std::set<std::uint32_t>> out(static_cast<std::size_t>(count));
    const auto piece = skin.pieces()->piece_of();
    const std::size_t k = std::size_t(skin.influences_per_vertex());
    for (std::size_t v = 0; v < skin.vertex_count(); ++v) {
        if (label[v] < 0) continue;
        for (std::size_t s = 0; s < k; ++s)
            if (skin.influence_weights()[v * k + s] > 0) out[std::size_t(label[v])].insert(piece[skin.influence_particles()[v * k + s]]);
    }
    return out;
}

// The largest ratio of a triangle edge's length now to its rest length over the mesh, and the
// fraction of triangles with an edge past 3x.
float worst_stretch(const Skin& skin, const Mesh& rest, float* fraction_past_3 = nullptr) {
    const auto& idx = skin.mesh().indices;
    const auto pos = skin.positions();
    float worst = 0;
    std::size_t past = 0;
    for (std::size_t t = 0; t < idx.size(); t += 3) {
        float tri = 0;
        for (int e = 0; e < 3; ++e) {
            const std::uint32_t a = idx[t + std::size_t(e)], b = idx[t + std::size_t((e + 1) % 3)];
            const float r = length(rest.positions[skin.copy_source(a)] - rest.positions[skin.copy_source(b)]);
            if (r < 1e-5f) continue;
            tri = std::max(tri, length(pos[a] - pos[b]) / r);
        }
        worst = std::max(worst, tri);
        past += tri > 3;
    }
    if (fraction_past_3) *fraction_past_3 = float(past) / float(idx.size() / 3);
    return worst;
}

// A slab stretching fast along x (velocity proportional to x) in free space: its links snap
// where the strain first passes break_strain and it flies apart in pieces.
struct PulledSlab {
    World world{WorldSettings{.substeps = 10, .gravity = {0, 0, 0}}};
    BodyId body;
    Mesh mesh;
    PulledSlab(float spacing, float speed, float break_strain) {
        BodySettings b;
        b.cage = cage::lattice({-0.4f, 0, 0}, {0.4f, 0.2f, 0.2f}, spacing);
        b.mass = 4;
        b.radius = spacing / 2;
        b.link_compliance = 1e-5f;
        b.break_strain = break_strain;
        body = world.add_body(b);
        const auto& rest = b.cage.positions;
        for (std::uint32_t i = 0; i < rest.size(); ++i)
            world.apply_impulse(body, i, {speed * rest[i].x / 0.4f * world.mass(body) / float(rest.size()), 0, 0});
        mesh = box_mesh({-0.4f, 0, 0}, {0.4f, 0.2f, 0.2f}, 6);
    }
    void step() { world.step(1.0f / 60); }
    // Steps `frames` frames, updating `skin` after each.
    void run(Skin& skin, int frames) {
        for (int f = 0; f < frames; ++f) {
            step();
            skin.update(world, body);
        }
    }
};

TEST(Pieces, AChainSplitsWhereItsLinksSnap) {
    std::vector<Link> chain;
    for (std::uint32_t i = 0; i + 1 < 10; ++i) chain.push_back({i, i + 1});
    Pieces p(10, chain);
    EXPECT_EQ(p.piece_count(), 1u);
    const std::uint32_t cut[] = {2, 6};  // links 2-3 and 6-7
    EXPECT_TRUE(p.break_links(cut));
    EXPECT_EQ(p.piece_count(), 3u);
    const auto piece = p.piece_of();
    for (std::uint32_t i = 0; i < 10; ++i) {
        const int part = i <= 2 ? 0 : i <= 6 ? 1 : 2;
        for (std::uint32_t j = 0; j < 10; ++j) {
            const int other = j <= 2 ? 0 : j <= 6 ? 1 : 2;
            EXPECT_EQ(piece[i] == piece[j], part == other) << i << " " << j;
        }
    }
    ASSERT_EQ(p.events().size(), 2u);
    std::uint32_t split = 0;
    for (const PieceEvent& e : p.events()) {
        EXPECT_EQ(p.particles_in(e.piece), e.particle_count);
        split += e.particle_count;
    }
    std::uint32_t kept = 0;
    for (std::uint32_t i = 0; i < 10; ++i) kept += piece[i] == 0;
    EXPECT_EQ(split + kept, 10u);
    EXPECT_EQ(p.particles_in(0), kept);
    // A link whose ends stay joined another way splits nothing.
    std::vector<Link> ring = chain;
    ring.push_back({9, 0});
    Pieces r(10, ring);
    const std::uint32_t one[] = {4};
    EXPECT_FALSE(r.break_links(one));
    EXPECT_EQ(r.piece_count(), 1u);
    EXPECT_TRUE(r.link_broken(4));
    const std::uint32_t bad[] = {10};
    EXPECT_THROW(r.break_links(bad), std::invalid_argument);
    EXPECT_THROW(Pieces(3, std::vector<Link>{{0, 3}}), std::invalid_argument);
}

TEST(Pieces, EveryPartOfAManyWaySplitGetsItsOwnPiece) {
    // A 6x6 grid cut into four quadrants at once, then one quadrant cut again.
    const int n = 6;
    std::vector<Link> links;
    const auto id = [&](int i, int j) { return std::uint32_t(j * n + i); };
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            if (i + 1 < n) links.push_back({id(i, j), id(i + 1, j)});
            if (j + 1 < n) links.push_back({id(i, j), id(i, j + 1)});
        }
    const auto quadrant = [&](std::uint32_t p) { return int(p % n >= 3) + 2 * int(p / n >= 3); };
    std::vector<std::uint32_t> cut;
    for (std::uint32_t l = 0; l < links.size(); ++l)
        if (quadrant(links[l][0]) != quadrant(links[l][1])) cut.push_back(l);
    Pieces p(std::size_t(n * n), links);
    EXPECT_TRUE(p.break_links(cut));
    EXPECT_EQ(p.piece_count(), 4u);
    EXPECT_EQ(p.events().size(), 3u);
    EXPECT_EQ(p.moved().size(), std::size_t(27));  // three quadrants of 9 left the first piece
    for (std::uint32_t a = 0; a < std::uint32_t(n * n); ++a)
        for (std::uint32_t b = 0; b < std::uint32_t(n * n); ++b)
            EXPECT_EQ(p.piece_of()[a] == p.piece_of()[b], quadrant(a) == quadrant(b));
    p.reset();
    EXPECT_EQ(p.piece_count(), 1u);
    EXPECT_FALSE(p.link_broken(cut[0]));
}

TEST(SkinTear, ASlabCutInTwoIsTwoRenderPiecesEachBoundToItsOwnParticles) {
    const Cage c = cage::lattice({-0.4f, 0, 0}, {0.4f, 0.2f, 0.2f}, 0.05f);
    const Mesh mesh = box_mesh({-0.4f, 0, 0}, {0.4f, 0.2f, 0.2f}, 6);
    Skin skin(mesh, c.positions, c.links, {.tear = true});
    std::printf("[ info     ] rest mesh: %zu vertices, %zu triangles\n", mesh.positions.size(), mesh.indices.size() / 3);
    std::vector<std::uint32_t> cut;
    for (std::uint32_t l = 0; l < c.links.size(); ++l)
        if ((c.positions[c.links[l][0]].x < -0.01f) != (c.positions[c.links[l][1]].x < -0.01f)) cut.push_back(l);
    skin.break_links(cut);
    ASSERT_EQ(skin.pieces()->piece_count(), 2u);
    ASSERT_EQ(skin.piece_events().size(), 1u);
    const PieceEvent e = skin.piece_events()[0];
    EXPECT_EQ(e.parent, 0u);
    EXPECT_EQ(e.particle_count + e.parent_particle_count, c.positions.size());
    EXPECT_EQ(std::min(e.particle_count, e.parent_particle_count), std::uint32_t(8 * 5 * 5));  // x < 0: 8 of 17 columns
    EXPECT_GT(skin.vertex_count(), mesh.positions.size());
    EXPECT_EQ(skin.mesh().indices.size(), mesh.indices.size());
    // The right half moves 1 m along x and turns a quarter about it; the left stays.
    std::vector<Vec3> x = c.positions;
    for (Vec3& p : x)
        if (p.x > -0.01f) p = Vec3{p.x + 1.0f, 0.1f - (p.z - 0.1f), 0.1f + (p.y - 0.1f)};
    for (int i = 0; i < 5; ++i) skin.update(x);  // the rotations converge from their cold start
    const auto parts = pieces_of_components(skin, mesh);
    ASSERT_EQ(parts.size(), 2u);
    EXPECT_EQ(parts[0].size(), 1u);
    EXPECT_EQ(parts[1].size(), 1u);
    EXPECT_NE(*parts[0].begin(), *parts[1].begin());
    EXPECT_LT(worst_stretch(skin, mesh), 1.05f);  // each piece moved rigidly
    // Every vertex bound to the right piece moved with it, the left ones stayed.
    for (std::size_t v = 0; v < skin.vertex_count(); ++v) {
        const std::size_t k = std::size_t(skin.influences_per_vertex());
        const bool right = skin.pieces()->piece_of()[skin.influence_particles()[v * k]] != skin.pieces()->piece_of()[0];
        const Vec3 r = mesh.positions[skin.copy_source(v)];
        const Vec3 want = right ? Vec3{r.x + 1.0f, 0.1f - (r.z - 0.1f), 0.1f + (r.y - 0.1f)} : r;
        EXPECT_LT(length(skin.positions()[v] - want), 1e-4f) << v;
    }
}

TEST(SkinTear, AnUntornSkinIsBitForBitThePlainSkin) {
    PulledSlab s(0.05f, 0.05f, 0.05f);  // slow: the slab stretches a little, whole
    Skin plain(s.mesh, s.world, s.body);
    Skin torn(s.mesh, s.world, s.body, {.tear = true});
    Skin torn_dq(s.mesh, s.world, s.body, {.method = SkinSettings::Method::dual_quaternion, .tear = true});
    Skin plain_dq(s.mesh, s.world, s.body, {.method = SkinSettings::Method::dual_quaternion});
    for (int f = 0; f < 30; ++f) {
        s.step();
        plain.update(s.world, s.body);
        torn.update(s.world, s.body);
        plain_dq.update(s.world, s.body);
        torn_dq.update(s.world, s.body);
        ASSERT_EQ(plain.vertex_count(), torn.vertex_count());
        ASSERT_EQ(0, std::memcmp(plain.positions().data(), torn.positions().data(), plain.vertex_count() * sizeof(Vec3)));
        ASSERT_EQ(0, std::memcmp(plain.normals().data(), torn.normals().data(), plain.vertex_count() * sizeof(Vec3)));
        ASSERT_EQ(0, std::memcmp(plain_dq.positions().data(), torn_dq.positions().data(), plain.vertex_count() * sizeof(Vec3)));
        ASSERT_EQ(plain.mesh().indices, torn.mesh().indices);
    }
    EXPECT_EQ(s.world.broken_link_count(s.body), 0u);
    EXPECT_EQ(torn.pieces()->piece_count(), 1u);
    EXPECT_TRUE(torn.piece_events().empty());
}

// A slab pulled apart in a World, coarse to fine, so fast that about half its links snap: it
// crumbles (partial cracks everywhere, particles hanging by a link or two, their frames barely
// determined) before it parts in two. Every render piece is bound to one particle piece, every
// piece of some size carries its own surface, one event per piece split off, and on every
// frame after the first break under 1% of the triangles have an edge past 3x its rest length
// (the plain skin: a fifth or more).
struct Pull {
    float spacing, speed, break_strain;
};
class PulledApart : public ::testing::TestWithParam<Pull> {};

TEST_P(PulledApart, AlmostNoTriangleIsStretchedAcrossACrack) {
    const Pull pull = GetParam();
    PulledSlab s(pull.spacing, pull.speed, pull.break_strain);
    Skin skin(s.mesh, s.world, s.body, {.tear = true});
    Skin plain(s.mesh, s.world, s.body);
    std::size_t events = 0;
    float worst = 0, worst_plain = 0, past = 0, past_plain = 0;
    for (int f = 0; f < 60; ++f) {
        s.step();
        skin.update(s.world, s.body);
        plain.update(s.world, s.body);
        for (const PieceEvent& e : skin.piece_events()) {
            EXPECT_EQ(e.body, s.body);
            EXPECT_EQ(e.particle_count, skin.pieces()->particles_in(e.piece));
            EXPECT_GT(e.time, 0.0);
            ++events;
        }
        if (s.world.broken_link_count(s.body) > 0) {
            float fraction = 0, fraction_plain = 0;
            worst = std::max(worst, worst_stretch(skin, s.mesh, &fraction));
            worst_plain = std::max(worst_plain, worst_stretch(plain, s.mesh, &fraction_plain));
            past = std::max(past, fraction);
            past_plain = std::max(past_plain, fraction_plain);
        }
    }
    std::printf("[ info     ] spacing %g: %zu of %zu links broke, %zu pieces; worst stretch %.2f (plain %.2f), "
                "triangles past 3x at most %.3f%% (plain %.2f%%)\n",
                double(pull.spacing), s.world.broken_link_count(s.body), s.world.body_settings(s.body).cage.links.size(),
                skin.pieces()->piece_count(), double(worst), double(worst_plain), 100.0 * double(past), 100.0 * double(past_plain));
    const std::size_t pieces = skin.pieces()->piece_count();
    EXPECT_GE(pieces, 2u);
    EXPECT_EQ(events + 1, pieces);
    const auto parts = pieces_of_components(skin, s.mesh);
    std::set<std::uint32_t> carried;
    for (const auto& p : parts) {
        EXPECT_EQ(p.size(), 1u);
        carried.insert(p.begin(), p.end());
    }
    for (std::uint32_t q = 0; q < pieces; ++q)
        if (skin.pieces()->particles_in(q) >= 10) {
            EXPECT_TRUE(carried.count(q)) << "piece " << q << " has no surface";
        }
    EXPECT_LT(past, 0.01f) << "spacing " << pull.spacing;
    EXPECT_GT(past_plain, 10 * past) << "the plain skin stretches across the gaps";
}

// Cage spacings 10, 5 and 2.5 cm (81, 425 and 2,673 particles), each at a pull that breaks it.
INSTANTIATE_TEST_SUITE_P(Spacings, PulledApart,
                         ::testing::Values(Pull{0.1f, 4.0f, 0.01f}, Pull{0.05f, 2.0f, 0.01f}, Pull{0.025f, 3.0f, 0.05f}));

TEST(SkinTear, ASlabPulledApartInAWorldEndsAsTwoRenderPieces) {
    PulledSlab s(0.05f, 2.0f, 0.01f);
    Skin skin(s.mesh, s.world, s.body, {.tear = true});
    s.run(skin, 40);
    ASSERT_EQ(skin.pieces()->piece_count(), 2u);
    const auto parts = pieces_of_components(skin, s.mesh);
    std::set<std::uint32_t> carried;
    for (const auto& p : parts) carried.insert(p.begin(), p.end());
    EXPECT_EQ(carried.size(), 2u);
    for (const auto& p : parts) EXPECT_EQ(p.size(), 1u);
    // Each piece's vertices lie on its own side of the gap between the two halves.
    const auto piece = skin.pieces()->piece_of();
    const auto x = s.world.positions(s.body);
    float lo[2] = {1e9f, 1e9f}, hi[2] = {-1e9f, -1e9f};
    for (std::size_t i = 0; i < x.size(); ++i) lo[piece[i]] = std::min(lo[piece[i]], x[i].x), hi[piece[i]] = std::max(hi[piece[i]], x[i].x);
    const int left = lo[0] < lo[1] ? 0 : 1;
    ASSERT_LT(hi[left], lo[1 - left]) << "the halves are apart";
    const std::size_t k = std::size_t(skin.influences_per_vertex());
    for (std::uint32_t i : skin.mesh().indices) {
        const std::uint32_t p = piece[skin.influence_particles()[i * k]];
        const float vx = skin.positions()[i].x;
        if (int(p) == left) EXPECT_LT(vx, lo[1 - left] - 0.01f);
        else EXPECT_GT(vx, hi[left] + 0.01f);
    }
}

TEST(SkinTear, ATornSkinIsTheSameOnTwoThreads) {
    PulledSlab s(0.05f, 2.0f, 0.01f);
    Skin serial(s.mesh, s.world, s.body, {.tear = true});
    Skin threaded(s.mesh, s.world, s.body, {.tear = true});
    pbdeform::test::TwoThreadExecutor two;
    for (int f = 0; f < 30; ++f) {
        s.step();
        serial.update(s.world, s.body);
        threaded.update(s.world, s.body, &two);
        ASSERT_EQ(serial.vertex_count(), threaded.vertex_count());
        ASSERT_EQ(serial.mesh().indices, threaded.mesh().indices);
        ASSERT_EQ(0, std::memcmp(serial.positions().data(), threaded.positions().data(), serial.vertex_count() * sizeof(Vec3)));
    }
    EXPECT_GT(serial.vertex_count(), s.mesh.positions.size());
}

TEST(SkinTear, UpdatesAfterTheBreakAllocateNothing) {
    PulledSlab s(0.05f, 2.0f, 0.01f);
    Skin skin(s.mesh, s.world, s.body, {.tear = true});
    s.run(skin, 40);
    ASSERT_EQ(skin.pieces()->piece_count(), 2u);
    // Updates that find no new break allocate nothing (the World's own steps are not counted;
    // a link may still snap now and then as the halves ring).
    s.world.step(1.0f / 60);
    skin.update(s.world, s.body);
    long allocations = 0;
    int steady = 0;
    for (int f = 0; f < 30; ++f) {
        const std::size_t broken = s.world.broken_link_count(s.body);
        s.world.step(1.0f / 60);
        if (s.world.broken_link_count(s.body) != broken) {
            skin.update(s.world, s.body);
            continue;
        }
        const long before = pbdeform_test::g_allocations.load();
        skin.update(s.world, s.body);
        allocations += pbdeform_test::g_allocations.load() - before;
        ++steady;
    }
    EXPECT_EQ(allocations, 0);
    EXPECT_GE(steady, 20);
}

TEST(SkinTear, BreaksWithinTheReserveAllocateNothing) {
    const Cage c = cage::lattice({-0.4f, 0, 0}, {0.4f, 0.2f, 0.2f}, 0.05f);
    const Mesh mesh = box_mesh({-0.4f, 0, 0}, {0.4f, 0.2f, 0.2f}, 6);
    Skin skin(mesh, c.positions, c.links, {.tear = true});
    std::vector<std::uint32_t> cut;
    for (std::uint32_t l = 0; l < c.links.size(); ++l)
        if ((c.positions[c.links[l][0]].x < 0.11f) != (c.positions[c.links[l][1]].x < 0.11f)) cut.push_back(l);
    const long before = pbdeform_test::g_allocations.load();
    skin.break_links(cut);
    skin.update(c.positions);
    EXPECT_EQ(pbdeform_test::g_allocations.load() - before, 0);
    EXPECT_EQ(skin.pieces()->piece_count(), 2u);
}

// The example wall shot through by its projectile, with its render mesh: many pieces (loose
// particles and chunks) and no render triangle stretched past 3x on any frame.
TEST(SkinTear, TheBreakableWallShotThroughKeepsEveryTriangleShort) {
    auto loaded = io::load_scene(PBDEFORM_SOURCE_DIR "/examples/breakable_wall.json");
    ASSERT_TRUE(loaded.ok());
    World world = io::make_world(*loaded.scene);
    const BodyId wall = world.body_at(0);
    ASSERT_TRUE(loaded.scene->skins[0] && loaded.scene->skins[0]->settings.tear);
    const Mesh& mesh = loaded.scene->skins[0]->mesh;  // meshes/wall.obj: 2.5 cm squares
    Skin skin(mesh, world, wall, loaded.scene->skins[0]->settings);
    Skin plain(mesh, world, wall);
    float worst = 0, worst_plain = 0;
    std::size_t events = 0;
    for (int f = 0; f < 60; ++f) {
        world.step(1.0f / 60);
        skin.update(world, wall);
        plain.update(world, wall);
        events += skin.piece_events().size();
        if (world.broken_link_count(wall) == 0) continue;
        worst = std::max(worst, worst_stretch(skin, mesh));
        worst_plain = std::max(worst_plain, worst_stretch(plain, mesh));
    }
    std::printf("[ info     ] wall: %zu links broke, %zu pieces, %zu vertices (%zu rest); worst stretch %.2f (plain %.2f)\n",
                world.broken_link_count(wall), skin.pieces()->piece_count(), skin.vertex_count(), mesh.positions.size(),
                double(worst), double(worst_plain));
    EXPECT_GT(world.broken_link_count(wall), 400u);
    EXPECT_GT(skin.pieces()->piece_count(), 10u);
    EXPECT_EQ(events + 1, skin.pieces()->piece_count());
    EXPECT_LT(worst, 3.0f);
    EXPECT_GT(worst_plain, 3.0f);
    for (const auto& p : pieces_of_components(skin, mesh)) EXPECT_EQ(p.size(), 1u);
}

TEST(SkinTear, ACopyTearsOnItsOwnAndARestoreStartsAgain) {
    PulledSlab s(0.05f, 2.0f, 0.01f);
    Skin skin(s.mesh, s.world, s.body, {.tear = true});
    const auto snapshot = s.world.save_snapshot();
    for (int f = 0; f < 40; ++f) s.step();
    Skin copy = skin;
    copy.update(s.world, s.body);
    EXPECT_EQ(copy.pieces()->piece_count(), 2u);
    EXPECT_EQ(skin.pieces()->piece_count(), 1u);  // the original saw no update
    EXPECT_EQ(skin.vertex_count(), s.mesh.positions.size());
    // Back to before the break: the copy is one piece again, with the binding as made, so with
    // its rotations started cold it is bit for bit a skin bound afresh.
    s.world.restore_snapshot(snapshot);
    copy.reset_rotations();
    copy.update(s.world, s.body);
    Skin fresh(s.mesh, s.world, s.body);
    fresh.update(s.world, s.body);
    EXPECT_EQ(copy.pieces()->piece_count(), 1u);
    EXPECT_EQ(copy.mesh().indices, s.mesh.indices);
    ASSERT_EQ(copy.vertex_count(), fresh.vertex_count());
    EXPECT_EQ(0, std::memcmp(copy.positions().data(), fresh.positions().data(), fresh.vertex_count() * sizeof(Vec3)));
}

TEST(SkinTear, TheSceneKeyTakesABoolean) {
    const std::string base = R"({"bodies": [{"name": "b", "lattice": {"min": [0, 0, 0], "max": [0.5, 0.5, 0.5], "spacing": 0.25},
        "skin": {"mesh": "meshes/wall.obj", "tear": TEAR}}]})";
    const auto with = [&](const std::string& v) {
        std::string t = base;
        t.replace(t.find("TEAR"), 4, v);
        return io::parse_scene(t, "scene.json", PBDEFORM_SOURCE_DIR "/examples");
    };
    const auto on = with("true");
    ASSERT_TRUE(on.ok());
    EXPECT_TRUE(on.scene->skins[0]->settings.tear);
    const auto bad = with("1");
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(bad.errors[0].find("/bodies/0/skin/tear: expected true or false"), std::string::npos) << bad.errors[0];
}

// --gltf moves one mesh by morph targets; a tearing skin's triangles change, so it is refused
// before anything is written, and the OBJ frames carry each frame's own triangles.
TEST(SkinTear, TheCommandWritesTornObjFramesAndRefusesAGlb) {
    if (std::string(PBDEFORM_CLI).empty()) GTEST_SKIP() << "built without the command";
    const std::filesystem::path dir = std::filesystem::temp_directory_path() / "pbdeform_skin_tear_cli";
    std::filesystem::remove_all(dir);
    const std::string scene = PBDEFORM_SOURCE_DIR "/examples/breakable_wall.json";
    const std::string glb = std::string(PBDEFORM_CLI) + " run " + scene + " --out " + (dir / "glb").string() +
                            " --gltf " + (dir / "wall.glb").string() + " --quiet 2>" + (dir.parent_path() / "pbdeform_skin_tear.log").string();
    const int rc = std::system(glb.c_str());
    ASSERT_TRUE(WIFEXITED(rc));
    EXPECT_EQ(WEXITSTATUS(rc), 2);
    EXPECT_FALSE(std::filesystem::exists(dir / "wall.glb"));
    const std::string run = std::string(PBDEFORM_CLI) + " run " + scene + " --out " + dir.string() +
                            " --duration 0.6 --obj-every 36 --quiet";
    ASSERT_EQ(std::system(run.c_str()), 0);
    const auto faces_and_vertices = [&](const char* name) {
        std::ifstream in(dir / "frames" / name);
        std::size_t v = 0, f = 0;
        for (std::string line; std::getline(in, line);) v += line.rfind("v ", 0) == 0, f += line.rfind("f ", 0) == 0;
        return std::array<std::size_t, 2>{v, f};
    };
    const auto before = faces_and_vertices("00000.obj"), after = faces_and_vertices("00036.obj");
    EXPECT_EQ(before[0], 4054u);
    EXPECT_GT(after[0], before[0]);   // the copies along the cracks
    EXPECT_EQ(after[1], before[1]);  // as many triangles, some on copies
    std::filesystem::remove_all(dir);
}

TEST(SkinTear, BadInputThrows) {
    const Cage c = cage::lattice({0, 0, 0}, {0.2f, 0.2f, 0.2f}, 0.1f);
    const Mesh mesh = box_mesh({0, 0, 0}, {0.2f, 0.2f, 0.2f});
    Skin skin(mesh, c.positions, c.links, {.tear = true});
    const std::uint32_t bad[] = {std::uint32_t(c.links.size())};
    EXPECT_THROW(skin.break_links(bad), std::invalid_argument);
    EXPECT_THROW(skin.copy_source(skin.vertex_count()), std::invalid_argument);
    World world;
    BodySettings other;
    other.cage = cage::lattice({0, 0, 0}, {0.3f, 0.3f, 0.3f}, 0.1f);
    const BodyId b = world.add_body(other);
    EXPECT_THROW(skin.tear(world, b), std::invalid_argument);
    EXPECT_THROW(skin.tear(world, BodyId{}), std::invalid_argument);
    std::vector<std::uint8_t> wrong(3);
    EXPECT_THROW(world.broken_links(b, wrong), std::invalid_argument);
    // Without tear the calls change nothing.
    Skin still(mesh, c.positions, c.links);
    const std::uint32_t some[] = {0, 1, 2};
    still.break_links(some);
    EXPECT_EQ(still.pieces(), nullptr);
    EXPECT_EQ(still.mesh().indices, mesh.indices);
}

}  // namespace
