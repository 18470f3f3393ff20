// The C# binding under Mono: the impact and skinned scenes stepped through it must give the
// C++ run's particles and skin bit for bit, and misuse must throw with the library's message.
// Usage: mono TestCsharp.exe EXAMPLES_DIR REFERENCE_DIR FRAMES
using System;
using System.Collections.Generic;
using System.IO;
using Pbdeform;

static class TestCsharp
{
    static int failures = 0;

    static void Check(bool ok, string what)
    {
        if (ok) return;
        Console.Error.WriteLine("FAILED: " + what);
        ++failures;
    }

    static void Throws<E>(Action a, string what, string mustSay = null) where E : Exception
    {
        try { a(); }
        catch (E e)
        {
            Check(e.Message.Length > 0 && (mustSay == null || e.Message.Contains(mustSay)), what + ": message '" + e.Message + "'");
            return;
        }
        catch (Exception e) { Check(false, what + ": threw " + e.GetType().Name + " (" + e.Message + ")"); return; }
        Check(false, what + ": did not throw");
    }

    static void Agree(string examples, string references, string scene, int frames)
    {
        using (var w = World.Load(Path.Combine(examples, scene + ".json")))
        {
            for (int f = 0; f < frames; ++f) w.Step();
            var got = new List<byte>();
            for (uint i = 0; i < w.BodyCount; ++i)
            {
                Body b = w.BodyAt(i);
                float[] p = w.Positions(b);
                var bytes = new byte[p.Length * 4];
                Buffer.BlockCopy(p, 0, bytes, 0, bytes.Length);
                got.AddRange(bytes);
                uint vc = w.SkinVertexCount(b);
                if (vc == 0) continue;
                var v = new float[3 * vc];
                w.SkinVertices(b, v);
                bytes = new byte[v.Length * 4];
                Buffer.BlockCopy(v, 0, bytes, 0, bytes.Length);
                got.AddRange(bytes);
            }
            byte[] want = File.ReadAllBytes(Path.Combine(references, scene + ".ref"));
            bool same = want.Length == got.Count;
            for (int k = 0; same && k < want.Length; ++k) same = want[k] == got[k];
            Check(same, scene + ": the C# run is bit-identical to the C++ run (" + got.Count + " of " + want.Length + " bytes)");
        }
    }

    static int Main(string[] args)
    {
        if (args.Length != 3) { Console.Error.WriteLine("usage: TestCsharp EXAMPLES REFERENCES FRAMES"); return 2; }
        int frames = int.Parse(args[2]);
        Agree(args[0], args[1], "impact", frames);
        Agree(args[0], args[1], "skinned_cube", frames);

        Throws<ArgumentException>(() => World.Load("/nonexistent/scene.json"), "a missing scene", "scene.json");
        using (var w = World.Load(Path.Combine(args[0], "impact.json")))
        using (var other = World.Create())
        {
            Body cube = w.BodyAt(0);
            Check(w.BodyName(cube) == w.BodyName(w.FindBody(w.BodyName(cube))), "names find their body");
            Throws<ArgumentException>(() => w.Step(0), "dt = 0");
            Throws<ArgumentException>(() => w.Step(float.NaN), "dt = NaN");
            Throws<ArgumentException>(() => w.Positions(cube, new float[3]), "a short buffer", "buffer");
            Throws<ArgumentException>(() => w.FindBody("nobody"), "an unknown name");
            Throws<ArgumentException>(() => w.Positions(new Body { Id = cube.Id + (1UL << 32) }), "a stale body", "stale");
            Throws<ArgumentException>(() => w.Positions(new Body { Id = 0 }), "a null body", "null");
            Throws<ArgumentException>(() => w.SetKinematicTarget(w.FindCollider(0), new float[] { 0, 0, 0 }, new float[] { 1, 0, 0, 0 }, 0.01f),
                                      "driving a fixed collider", "kinematic");
            Throws<ArgumentException>(() => w.FindCollider(1000), "a collider out of range");
            Throws<ArgumentException>(() => w.RestoreSnapshot(new byte[] { 1, 2, 3 }), "a damaged snapshot");
            Check(w.Time == 0, "misuse leaves the world untouched");
            byte[] snap = w.SaveSnapshot();
            w.Step();
            float[] after = w.Positions(cube);
            w.RestoreSnapshot(snap);
            w.Step();
            float[] again = w.Positions(cube);
            bool same = true;
            for (int k = 0; k < after.Length; ++k) same &= after[k] == again[k];
            Check(same, "a snapshot restores the run");
            float[] c = w.Positions(cube);
            RayHit? hit = w.RayCast(new float[] { c[0], c[1] + 10, c[2] }, new float[] { 0, -1, 0 });
            Check(hit.HasValue && hit.Value.Body.Id == cube.Id, "a ray from above hits the cube");
            Check(!w.RayCast(new float[] { c[0] + 100, c[1], c[2] }, new float[] { 0, 1, 0 }).HasValue, "a ray elsewhere misses");
            w.RemoveBody(cube);
            Check(w.BodyCount == 0, "a removed body is gone");
            Throws<ArgumentException>(() => w.Positions(cube), "a removed body's handle", "stale");
            w.Step();
        }
        if (failures > 0) { Console.Error.WriteLine(failures + " checks failed"); return 1; }
        Console.WriteLine("C# binding " + World.Version + ": bit-identical to the C++ run; misuse throws");
        return 0;
    }
}
