using System.Runtime.InteropServices;

namespace Virtooair.Core
{
    /// <summary>float32 &lt;-&gt; bits without unsafe code or APIs missing from older .NET profiles.</summary>
    public static class BitsConverter
    {
        [StructLayout(LayoutKind.Explicit)]
        struct Union
        {
            [FieldOffset(0)] public uint U;
            [FieldOffset(0)] public float F;
        }

        public static float SingleFromBits(uint bits)
        {
            Union u = default(Union);
            u.U = bits;
            return u.F;
        }

        public static uint BitsFromSingle(float f)
        {
            Union u = default(Union);
            u.F = f;
            return u.U;
        }

        /// <summary>Little-endian float32 at <paramref name="off"/>, independent of the host's byte order.</summary>
        public static float ReadSingleLE(byte[] b, int off)
        {
            return SingleFromBits((uint)b[off] | ((uint)b[off + 1] << 8) | ((uint)b[off + 2] << 16) | ((uint)b[off + 3] << 24));
        }
    }
}
