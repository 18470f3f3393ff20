// pbdeform for C# (Unity, Godot .NET, tools): P/Invoke over the C API of libpbdeform.so
// (pbdeform.dll, libpbdeform.dylib). A World owns its native world through a SafeHandle;
// every error code becomes an exception carrying the library's message:
// ArgumentException (bad argument, bad scene, short buffer), InvalidOperationException
// (wrong state), OutOfMemoryException. Arrays are the caller's: reuse them every frame.
using System;
using System.Runtime.InteropServices;

namespace Pbdeform
{
    internal static class Native
    {
        const string Lib = "pbdeform";

        [StructLayout(LayoutKind.Sequential)]
        public struct WorldSettings
        {
            public int substeps, iterations;
            public float gx, gy, gz;
            public ulong seed;
            public int threads;
        }

        [StructLayout(LayoutKind.Sequential)]
        public struct RayHit
        {
            public ulong body;
            public uint particle;
            public int triangle;
            public float distance;
            public float px, py, pz, nx, ny, nz;
        }

        [DllImport(Lib)] public static extern IntPtr pbd_version();
        [DllImport(Lib)] public static extern IntPtr pbd_last_error();
        [DllImport(Lib)] public static extern WorldSettings pbd_world_settings_default();
        [DllImport(Lib)] public static extern IntPtr pbd_world_load([MarshalAs(UnmanagedType.LPUTF8Str)] string path);
        [DllImport(Lib)] public static extern IntPtr pbd_world_create(ref WorldSettings settings);
        [DllImport(Lib)] public static extern void pbd_world_destroy(IntPtr w);
        [DllImport(Lib)] public static extern int pbd_world_step(WorldHandle w, float dt);
        [DllImport(Lib)] public static extern float pbd_world_frame_dt(WorldHandle w);
        [DllImport(Lib)] public static extern double pbd_world_duration(WorldHandle w);
        [DllImport(Lib)] public static extern double pbd_world_time(WorldHandle w);
        [DllImport(Lib)] public static extern uint pbd_world_body_count(WorldHandle w);
        [DllImport(Lib)] public static extern uint pbd_world_collider_count(WorldHandle w);
        [DllImport(Lib)] public static extern ulong pbd_world_body_at(WorldHandle w, uint i);
        [DllImport(Lib)] public static extern double pbd_world_kinetic_energy(WorldHandle w);
        [DllImport(Lib)] public static extern int pbd_world_save_snapshot(WorldHandle w, byte[] bytes, UIntPtr capacity, out UIntPtr size);
        [DllImport(Lib)] public static extern int pbd_world_restore_snapshot(WorldHandle w, byte[] bytes, UIntPtr size);
        [DllImport(Lib)] public static extern ulong pbd_body_find(WorldHandle w, [MarshalAs(UnmanagedType.LPUTF8Str)] string name);
        [DllImport(Lib)] public static extern IntPtr pbd_body_name(WorldHandle w, ulong b);
        [DllImport(Lib)] public static extern uint pbd_body_particle_count(WorldHandle w, ulong b);
        [DllImport(Lib)] public static extern int pbd_body_positions(WorldHandle w, ulong b, [Out] float[] xyz, uint count);
        [DllImport(Lib)] public static extern int pbd_body_velocities(WorldHandle w, ulong b, [Out] float[] xyz, uint count);
        [DllImport(Lib)] public static extern int pbd_body_apply_impulse(WorldHandle w, ulong b, uint particle, float[] impulse);
        [DllImport(Lib)] public static extern uint pbd_body_skin_vertex_count(WorldHandle w, ulong b);
        [DllImport(Lib)] public static extern uint pbd_body_skin_index_count(WorldHandle w, ulong b);
        [DllImport(Lib)] public static extern int pbd_body_skin_vertices(WorldHandle w, ulong b, [Out] float[] xyz, uint count);
        [DllImport(Lib)] public static extern int pbd_body_skin_normals(WorldHandle w, ulong b, [Out] float[] xyz, uint count);
        [DllImport(Lib)] public static extern int pbd_body_skin_indices(WorldHandle w, ulong b, [Out] uint[] indices, uint count);
        [DllImport(Lib)] public static extern int pbd_body_remove(WorldHandle w, ulong b);
        [DllImport(Lib)] public static extern int pbd_collider_remove(WorldHandle w, ulong c);
        [DllImport(Lib)] public static extern ulong pbd_collider_find(WorldHandle w, uint sceneIndex);
        [DllImport(Lib)] public static extern int pbd_collider_set_kinematic_target(WorldHandle w, ulong c, float[] position, float[] rotation, float dt);
        [DllImport(Lib)] public static extern int pbd_collider_position(WorldHandle w, ulong c, [Out] float[] position);
        [DllImport(Lib)] public static extern int pbd_collider_impulse(WorldHandle w, ulong c, [Out] float[] linear, [Out] float[] angular);
        [DllImport(Lib)] public static extern int pbd_world_ray_cast(WorldHandle w, float[] origin, float[] direction, float maxDistance, out RayHit hit);

        public static string LastError() { return Marshal.PtrToStringAnsi(pbd_last_error()) ?? ""; }
    }

    /// <summary>Owns a native pbd_world; released once, by Dispose or the finaliser.</summary>
    public sealed class WorldHandle : SafeHandle
    {
        public WorldHandle() : base(IntPtr.Zero, true) { }
        public WorldHandle(IntPtr p) : base(IntPtr.Zero, true) { SetHandle(p); }
        public override bool IsInvalid { get { return handle == IntPtr.Zero; } }
        protected override bool ReleaseHandle() { Native.pbd_world_destroy(handle); return true; }
    }

    /// <summary>A body of a World (0: none).</summary>
    public struct Body { public ulong Id; }
    /// <summary>A collider of a World (0: none).</summary>
    public struct Collider { public ulong Id; }

    public struct RayHit
    {
        public Body Body;
        public uint Particle;
        public int Triangle;
        public float Distance;
        public float[] Point, Normal;
    }

    public sealed class World : IDisposable
    {
        readonly WorldHandle handle;

        World(WorldHandle h) { handle = h; }

        public static string Version { get { return Marshal.PtrToStringAnsi(Native.pbd_version()); } }

        /// <summary>A world as a scene file describes it.</summary>
        public static World Load(string scenePath)
        {
            IntPtr p = Native.pbd_world_load(scenePath);
            if (p == IntPtr.Zero) throw new ArgumentException(Native.LastError());
            return new World(new WorldHandle(p));
        }

        /// <summary>An empty world.</summary>
        public static World Create(int substeps = 10, int iterations = 1, float gravityY = -9.81f, int threads = 1)
        {
            var s = Native.pbd_world_settings_default();
            s.substeps = substeps;
            s.iterations = iterations;
            s.gy = gravityY;
            s.threads = threads;
            IntPtr p = Native.pbd_world_create(ref s);
            if (p == IntPtr.Zero) throw new ArgumentException(Native.LastError());
            return new World(new WorldHandle(p));
        }

        public void Dispose() { handle.Dispose(); }

        static void Check(int rc)
        {
            if (rc >= 0) return;
            string what = Native.LastError();
            switch (rc)
            {
                case -3: throw new InvalidOperationException(what);
                case -4: throw new OutOfMemoryException(what);
                default: throw new ArgumentException(what);
            }
        }
        static T CheckedValue<T>(T v, bool zero) { if (zero && Native.LastError().Length > 0) Check(-1); return v; }

        public void Step(float dt) { Check(Native.pbd_world_step(handle, dt)); }
        public void Step() { Step(FrameDt); }
        public float FrameDt { get { return Native.pbd_world_frame_dt(handle); } }
        public double Duration { get { return Native.pbd_world_duration(handle); } }
        public double Time { get { return Native.pbd_world_time(handle); } }
        public uint BodyCount { get { return Native.pbd_world_body_count(handle); } }
        public uint ColliderCount { get { return Native.pbd_world_collider_count(handle); } }
        public double KineticEnergy { get { return Native.pbd_world_kinetic_energy(handle); } }

        public Body BodyAt(uint i) { ulong b = Native.pbd_world_body_at(handle, i); return new Body { Id = CheckedValue(b, b == 0) }; }
        public Body FindBody(string name)
        {
            ulong b = Native.pbd_body_find(handle, name);
            if (b == 0) throw new ArgumentException("no body named '" + name + "'");
            return new Body { Id = b };
        }
        public string BodyName(Body b) { return Marshal.PtrToStringAnsi(Native.pbd_body_name(handle, b.Id)); }
        public uint ParticleCount(Body b) { uint n = Native.pbd_body_particle_count(handle, b.Id); return CheckedValue(n, n == 0); }

        /// <summary>Positions as x, y, z triples into xyz (at least 3 * ParticleCount floats).</summary>
        public void Positions(Body b, float[] xyz) { Check(Native.pbd_body_positions(handle, b.Id, xyz, (uint)(xyz.Length / 3))); }
        public float[] Positions(Body b) { var a = new float[3 * ParticleCount(b)]; Positions(b, a); return a; }
        public void Velocities(Body b, float[] xyz) { Check(Native.pbd_body_velocities(handle, b.Id, xyz, (uint)(xyz.Length / 3))); }
        public void ApplyImpulse(Body b, uint particle, float x, float y, float z)
        {
            Check(Native.pbd_body_apply_impulse(handle, b.Id, particle, new[] { x, y, z }));
        }

        /// <summary>0 when the body has no skin.</summary>
        public uint SkinVertexCount(Body b) { return Native.pbd_body_skin_vertex_count(handle, b.Id); }
        /// <summary>Deforms the skin to the body now and writes its vertices (x, y, z triples).</summary>
        public void SkinVertices(Body b, float[] xyz) { Check(Native.pbd_body_skin_vertices(handle, b.Id, xyz, (uint)(xyz.Length / 3))); }
        public void SkinNormals(Body b, float[] xyz) { Check(Native.pbd_body_skin_normals(handle, b.Id, xyz, (uint)(xyz.Length / 3))); }
        public uint[] SkinIndices(Body b)
        {
            var a = new uint[Native.pbd_body_skin_index_count(handle, b.Id)];
            Check(Native.pbd_body_skin_indices(handle, b.Id, a, (uint)a.Length));
            return a;
        }

        /// <summary>Takes a body or collider out; its handle is stale from then on.</summary>
        public void RemoveBody(Body b) { Check(Native.pbd_body_remove(handle, b.Id)); }
        public void RemoveCollider(Collider c) { Check(Native.pbd_collider_remove(handle, c.Id)); }

        public Collider FindCollider(uint sceneIndex) { ulong c = Native.pbd_collider_find(handle, sceneIndex); return new Collider { Id = CheckedValue(c, c == 0) }; }
        /// <summary>Drives a kinematic collider to a pose (rotation w, x, y, z) dt seconds ahead.</summary>
        public void SetKinematicTarget(Collider c, float[] position, float[] rotationWxyz, float dt)
        {
            Check(Native.pbd_collider_set_kinematic_target(handle, c.Id, position, rotationWxyz, dt));
        }
        public float[] ColliderPosition(Collider c) { var p = new float[3]; Check(Native.pbd_collider_position(handle, c.Id, p)); return p; }
        /// <summary>Linear (N s) and angular (N m s) impulse contacts gave the collider last step.</summary>
        public void ColliderImpulse(Collider c, float[] linear, float[] angular) { Check(Native.pbd_collider_impulse(handle, c.Id, linear, angular)); }

        public RayHit? RayCast(float[] origin, float[] direction, float maxDistance = float.MaxValue)
        {
            Native.RayHit h;
            int rc = Native.pbd_world_ray_cast(handle, origin, direction, maxDistance, out h);
            Check(rc);
            if (rc == 0) return null;
            return new RayHit {
                Body = new Body { Id = h.body }, Particle = h.particle, Triangle = h.triangle, Distance = h.distance,
                Point = new[] { h.px, h.py, h.pz }, Normal = new[] { h.nx, h.ny, h.nz } };
        }

        public byte[] SaveSnapshot()
        {
            UIntPtr size;
            Check(Native.pbd_world_save_snapshot(handle, null, UIntPtr.Zero, out size));
            var bytes = new byte[(long)size.ToUInt64()];
            Check(Native.pbd_world_save_snapshot(handle, bytes, (UIntPtr)bytes.Length, out size));
            return bytes;
        }
        public void RestoreSnapshot(byte[] bytes) { Check(Native.pbd_world_restore_snapshot(handle, bytes, (UIntPtr)bytes.Length)); }
    }
}
