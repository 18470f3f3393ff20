// Closest-point queries against a static triangle mesh through a bounding-volume hierarchy.
// The sign of the distance comes from angle-weighted pseudo-normals (Baerentzen & Aanaes
// 2005), right for closed meshes wherever the closest point falls (face, edge or corner).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "pbdeform/settings.h"

namespace pbdeform::collision {

class MeshBvh {
public:
    explicit MeshBvh(const TriangleMesh& mesh);

    struct Hit {
        float distance;  // signed: negative behind the surface (inside a closed mesh)
        Vec3 normal;     // unit, pointing to the front / outside
    };
    Hit closest(Vec3 p) const;
    Vec3 bounds_min() const { return nodes_.front().lo; }
    Vec3 bounds_max() const { return nodes_.front().hi; }
    bool closed() const { return closed_; }
    std::size_t triangles() const { return tri_.size(); }

private:
    struct Node {
        Vec3 lo, hi;
        std::uint32_t first;  // leaf: first index into order_; inner: left child (right = first + 1)
        std::uint32_t count;  // leaf: triangle count; inner: 0
    };
    void build(std::uint32_t node, std::uint32_t begin, std::uint32_t end);

    std::vector<Vec3> v_;
    std::vector<std::array<std::uint32_t, 3>> tri_;
    std::vector<Vec3> face_n_;                     // unit face normals
    std::vector<Vec3> vertex_n_;                   // angle-weighted pseudo-normals
    std::vector<std::array<Vec3, 3>> edge_n_;      // per triangle edge (v0v1, v1v2, v2v0)
    std::vector<Vec3> centroid_;
    std::vector<std::uint32_t> order_;
    std::vector<Node> nodes_;
    bool closed_ = false;
};

// nullptr when the mesh is usable, else what is wrong.
const char* validate_mesh(const TriangleMesh& mesh);

}  // namespace pbdeform::collision
