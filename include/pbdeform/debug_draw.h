// Debug drawing, as Jolt's DebugRenderer and Box2D's b2DebugDraw: the host implements the
// three primitives with its own renderer and World::debug_draw calls them with what the
// World holds now (links coloured by strain, particles, the bodies' surfaces, contacts,
// colliders). Nothing is kept between calls.
#pragma once

#include "pbdeform/math.h"

namespace pbdeform {

struct DebugColour {
    float r = 1, g = 1, b = 1, a = 1;
};

class DebugRenderer {
public:
    virtual ~DebugRenderer() = default;
    virtual void line(Vec3 from, Vec3 to, DebugColour colour) = 0;
    virtual void point(Vec3 at, float radius, DebugColour colour) = 0;
    // Counter-clockwise seen from outside.
    virtual void triangle(Vec3 a, Vec3 b, Vec3 c, DebugColour colour) = 0;
};

struct DebugDrawSettings {
    bool links = true;       // lines, by strain: blue compressed, grey at rest, red stretched
    bool particles = false;  // points of the contact radius
    bool surfaces = true;    // the bodies' surface triangles (cage.surface), by mean strain
    bool contacts = true;    // short lines along the contact normals
    bool colliders = true;   // outlines: circles, box edges, capsules, a square of a plane
    float full_strain = 0.05f;  // |strain| drawn at full colour
};

// The strain colour debug_draw uses: grey at 0, toward blue (compressed) or red (stretched),
// full at |strain| >= full.
DebugColour strain_colour(float strain, float full);

}  // namespace pbdeform
