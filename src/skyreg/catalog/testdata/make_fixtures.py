#!/usr/bin/python3
"""Writes the catalogue test fixtures in their exact file formats (run from this directory).

Values are the published catalogue values of a few famous stars (rounded as the formats
round them); a few extra rows exercise blank and flagged fields and are marked below. The
column layouts are the ReadMe byte-by-byte descriptions of CDS I/239, I/311, I/259 and the
KStars binary star data description (kstars/data/README.binfileformat).
"""
import math
import os
import struct


def fixed(length, fields, separators=()):
    """fields: list of (first_byte, last_byte, text) with 1-based inclusive bytes; text is
    right-justified in its range. separators: 1-based bytes that hold '|'."""
    line = [' '] * length
    for first, last, text in fields:
        width = last - first + 1
        assert len(text) <= width, (first, last, text)
        text = text.rjust(width)
        line[first - 1:last] = list(text)
    for pos in separators:
        assert line[pos - 1] == ' ', (pos, ''.join(line))
        line[pos - 1] = '|'
    return ''.join(line)


# '|' positions of the CDS files: the byte before each field of the ReadMe (for hip_main the
# HIP field is "|" + I6 right-aligned in bytes 3-14; Tycho-2's TYC1-3 and HIP+CCDM are one field).
HIP1_FIELD_STARTS = [3, 16, 18, 30, 42, 48, 50, 52, 65, 78, 80, 88, 97, 106, 113, 120, 127, 134,
                     141, 147, 153, 159, 165, 171, 177, 183, 189, 195, 201, 205, 211, 218, 225,
                     231, 238, 244, 246, 253, 259, 261, 266, 271, 273, 275, 283, 290, 296, 300,
                     302, 308, 314, 322, 324, 326, 328, 339, 341, 344, 347, 349, 351, 353, 356,
                     360, 368, 374, 380, 386, 388, 391, 398, 409, 420, 431, 436, 449]
TYC2_FIELD_STARTS = [14, 16, 29, 42, 50, 58, 62, 66, 71, 76, 84, 92, 95, 99, 103, 107, 111, 118,
                     124, 131, 137, 141, 143, 153, 166, 179, 184, 189, 195, 201, 203]


def f(value, fmt):
    return '' if value is None else format(value, fmt)


# ---------------------------------------------------------------------------------------------
# Hipparcos 1997 (I/239) values, epoch J1991.25.
HIP1 = [
    # HIP, RAhms, DEdms, Vmag, RAdeg, DEdeg, Plx, pmRA, pmDE, B-V, Hpmag, HD
    (32349, '06 45 09.25', '-16 42 47.3', -1.44, 101.28854105, -16.71314306, 379.21, -546.01,
     -1223.08, 0.009, -1.0876, 48915),
    (27989, '05 55 10.29', '+07 24 25.3', 0.45, 88.79287161, 7.40703634, 7.63, 27.33, 10.86,
     1.500, 0.4076, 39801),
    (26311, '05 36 12.81', '-01 12 06.9', 1.69, 84.05338572, -1.20192023, 2.43, 1.49, -1.06,
     -0.184, 1.6160, 37128),
    (11767, '02 31 47.08', '+89 15 50.9', 1.97, 37.94614689, 89.26413805, 7.56, 44.22, -11.74,
     0.636, 2.1077, 8890),
    (91262, '18 36 56.19', '+38 46 58.8', 0.03, 279.23410832, 38.78299311, 128.93, 201.02,
     287.46, -0.001, 0.0868, 172167),
    # Fixture row: no astrometric solution (blank RAdeg..pmDE, position from RAhms/DEdms), no Hp.
    (120001, '12 00 00.00', '-45 30 00.0', 10.50, None, None, None, None, None, None, None, None),
    # Fixture row: a negative parallax, as Hipparcos allows.
    (120002, '23 59 59.99', '+00 00 01.0', 9.80, 359.99995833, 0.00027778, -1.25, 3.10, -2.20,
     0.540, 9.9012, None),
]


def hip1_line(r):
    hip, rahms, dedms, v, ra, de, plx, pmra, pmde, bv, hp, hd = r
    return fixed(449, [
        (1, 1, 'H'), (9, 14, str(hip)), (16, 16, ' '), (18, 28, rahms), (30, 40, dedms),
        (42, 46, f(v, '5.2f')), (48, 48, ' '), (50, 50, 'H'), (52, 63, f(ra, '012.8f')),
        (65, 76, f(de, '+012.8f')), (78, 78, ' '), (80, 86, f(plx, '7.2f')),
        (88, 95, f(pmra, '8.2f')), (97, 104, f(pmde, '8.2f')), (106, 111, '  0.50'),
        (113, 118, '  0.40'), (120, 125, '  0.60'), (127, 132, '  0.55'), (134, 139, '  0.45'),
        (211, 216, str(hip)), (246, 251, f(bv, '6.3f')), (275, 281, f(hp, '7.4f')),
        (391, 396, f(hd, 'd')), (436, 447, 'A0V'), (449, 449, 'S'),
    ], separators=[p - 1 for p in HIP1_FIELD_STARTS])


# Hipparcos new reduction (I/311, van Leeuwen 2007) values, epoch J1991.25.
HIP2 = [
    # HIP, RAdeg, DEdeg, Plx, pmRA, pmDE, Hpmag, B-V
    (32349, 101.28854080, -16.71314317, 379.21, -546.01, -1223.07, -1.0876, 0.009),
    (27989, 88.79287083, 7.40703653, 6.55, 24.95, 9.56, 0.4076, 1.500),
    (11767, 37.94614446, 89.26413779, 7.54, 44.48, -11.85, 2.1077, 0.636),
    (91262, 279.23410163, 38.78299453, 130.23, 200.94, 286.23, 0.0868, -0.001),
]


def hip2_line(r):
    hip, ra, de, plx, pmra, pmde, hp, bv = r
    return fixed(276, [
        (1, 6, str(hip)), (8, 10, '5'), (12, 12, '1'), (14, 14, '1'),
        (16, 28, format(math.radians(ra), '13.10f')), (30, 42, format(math.radians(de), '13.10f')),
        (44, 50, f(plx, '7.2f')), (52, 59, f(pmra, '8.2f')), (61, 68, f(pmde, '8.2f')),
        (70, 75, '  0.12'), (77, 82, '  0.11'), (84, 89, '  0.15'), (91, 96, '  0.13'),
        (98, 103, '  0.12'), (105, 107, '120'), (109, 113, ' 0.25'), (115, 116, ' 0'),
        (118, 123, '   0.0'), (125, 128, '   0'), (130, 136, f(hp, '7.4f')),
        (138, 143, '0.0004'), (145, 149, '0.012'), (151, 151, '0'), (153, 158, f(bv, '6.3f')),
        (160, 164, '0.004'), (166, 171, ' 0.050'),
    ] + [(172 + 7 * i, 178 + 7 * i, '   0.00') for i in range(15)])


# Tycho-2 (I/259) rows.
TYC2 = [
    # TYC1, TYC2, TYC3, pflag, RAm, DEm, pmRA, pmDE, BT, VT, HIP, RAobs, DEobs, epRA, epDE
    # TYC 1-8-1, the first record of catalog.dat.
    (1, 8, 1, ' ', 2.31750494, 2.23184345, -16.3, -9.0, 12.146, 12.146, None, 2.31754222,
     2.23186444, 1.67, 1.54),
    # Polaris (HIP 11767), mean position at J2000.
    (4628, 237, 1, ' ', 37.95456067, 89.26410897, 44.2, -11.7, 2.756, 2.067, 11767, 37.94614689,
     89.26413805, 1.25, 1.25),
    # Fixture row: pflag X (no mean position or motion) and only VT.
    (5949, 2777, 1, 'X', None, None, None, None, None, 11.320, None, 120.50000000, -18.25000000,
     1.55, 1.61),
    # Fixture row: only BT.
    (9537, 12, 2, ' ', 359.99000000, -89.50000000, 5.0, -3.0, 12.870, None, None, 359.98990000,
     -89.49990000, 1.40, 1.45),
]


def tyc2_line(r):
    t1, t2, t3, pflag, ram, dem, pmra, pmde, bt, vt, hip, ra, de, epra, epde = r
    return fixed(206, [
        (1, 4, format(t1, '04d')), (6, 10, format(t2, '05d')), (12, 12, str(t3)),
        (14, 14, pflag), (16, 27, f(ram, '12.8f')), (29, 40, f(dem, '12.8f')),
        (42, 48, f(pmra, '7.1f')), (50, 56, f(pmde, '7.1f')), (58, 60, '' if ram is None else ' 68'),
        (62, 64, '' if ram is None else ' 73'), (66, 69, '' if ram is None else ' 1.7'),
        (71, 74, '' if ram is None else ' 1.8'), (76, 82, '' if ram is None else '1958.89'),
        (84, 90, '' if ram is None else '1951.94'), (92, 93, '' if ram is None else ' 4'),
        (95, 97, '1.0'), (99, 101, '1.0'), (103, 105, '0.9'), (107, 109, '1.0'),
        (111, 116, f(bt, '6.3f')), (118, 122, '' if bt is None else '0.158'),
        (124, 129, f(vt, '6.3f')), (131, 135, '' if vt is None else '0.223'), (137, 139, '999'),
        (141, 141, ' '), (143, 148, f(hip, 'd')),
        (153, 164, f(ra, '12.8f')), (166, 177, f(de, '12.8f')), (179, 182, f(epra, '4.2f')),
        (184, 187, f(epde, '4.2f')), (189, 193, ' 88.0'), (195, 199, '100.8'), (201, 201, ' '),
        (203, 206, '-0.2'),
    ], separators=[p - 1 for p in TYC2_FIELD_STARTS])


def write(name, lines, newline='\n'):
    with open(name, 'w', newline='') as out:
        for line in lines:
            out.write(line + newline)


def kstars_binary(path, names_path):
    """Three stars in the KStars binary star format (J1991.25 Hipparcos values, as the Debian
    files hold), with their names in a starnames.dat of the same layout as KStars'."""
    stars = [  # RA h*1e6, Dec deg*1e5, pmRA*10, pmDec*10, plx*10, HD, mag*100, B-V*100, SpT, flags
        (round(101.28854105 / 15 * 1e6), round(-16.71314306 * 1e5), -5460, -12231, 3792, 48915,
         -144, 1, b'A0', 1),
        (round(88.79287161 / 15 * 1e6), round(7.40703634 * 1e5), 273, 109, 76, 39801, 45, 150,
         b'M2', 5),
        (round(37.94614689 / 15 * 1e6), round(89.26413805 * 1e5), 442, -117, 76, 8890, 197, 64,
         b'F7', 1),
    ]
    names = [(b'alp CMa', b'Sirius'), (b'alp Ori', b'Betelgeuse'), (b'alp UMi', b'Polaris')]

    def header(text, fields, index):
        out = text.ljust(124, b'\0') + b'SK' + bytes([1]) + struct.pack('<H', len(fields))
        for name, size, dtype, scale in fields:
            out += struct.pack('<10sbBi', name, size, dtype, scale)
        out += struct.pack('<I', len(index))
        return out

    fields = [(b'RA', 4, 5, 1000000), (b'Dec', 4, 5, 100000), (b'dRA', 4, 5, 10),
              (b'dDec', 4, 5, 10), (b'parallax', 4, 5, 10), (b'HD', 4, 5, 10), (b'mag', 2, 3, 100),
              (b'bv_index', 2, 3, 100), (b'spec_type', 2, 7, 0), (b'flags', 1, 0, 0),
              (b'unused', 1, 0, 100)]
    # Two trixels: the first holds star 0, the second stars 1 and 2.
    head_len = 124 + 2 + 1 + 2 + 16 * len(fields) + 4 + 12 * 2 + 5
    index = [(0, head_len, 1), (1, head_len + 32, 2)]
    out = header(b'KStars Star Data v1.0. skyreg test fixture.', fields, index)
    for trixel, offset, count in index:
        out += struct.pack('<III', trixel, offset, count)
    out += struct.pack('<hBH', 800, 3, 2)
    assert len(out) == head_len
    for s in stars:
        out += struct.pack('<iiiiiihh2sbb', *s[:8], s[8], s[9], 0)
    with open(path, 'wb') as fo:
        fo.write(out)

    name_fields = [(b'bayerName', 8, 7, 0), (b'longName', 32, 7, 0)]
    name_head_len = 124 + 2 + 1 + 2 + 16 * 2 + 4 + 12
    out = header(b'KStars Star Name Data v1.0. skyreg test fixture.', name_fields, [0])
    out += struct.pack('<III', 0, name_head_len, len(names))
    for bayer, long_name in names:
        out += bayer.ljust(8, b'\0') + long_name.ljust(32, b'\0')
    with open(names_path, 'wb') as fo:
        fo.write(out)


if __name__ == '__main__':
    write('hip_main.dat', [hip1_line(r) for r in HIP1])
    write('hip2.dat', [hip2_line(r) for r in HIP2])
    write('tycho2_catalog.dat', [tyc2_line(r) for r in TYC2], newline='\r\n')  # as on the CD
    with open('stars.csv', 'w') as out:
        out.write('ID,Name,RA,Dec,Mag,pmRA,pmDec,Parallax,bv\n')
        out.write('HIP 32349,Sirius,101.28715533,-16.71611586,-1.46,-546.01,-1223.07,379.21,0.00\n')
        out.write('HIP 27989,"Betelgeuse, alpha Ori",88.79293899,7.40706399,0.42,27.54,11.30,'
                  '6.55,1.85\n')
        out.write('\n')
        out.write('HIP 11767,Polaris,37.95456067,89.26410897,1.98,,,,\n')  # no pm / parallax
    with open('gaia.csv', 'w') as out:
        out.write('# Gaia archive style export (DR3 values)\n')
        out.write('source_id,ra,dec,parallax,pmra,pmdec,phot_g_mean_mag\n')
        out.write('4472832130942575872,269.44850252543836,4.739420051112412,546.975939730948,'
                  '-801.5509783684709,10362.394206546573,8.193557\n')  # Barnard's star
        out.write('"4472832130942575873",269.4500,4.7400,,,,17.25\n')  # a 2-parameter row
    os.makedirs('kstars_binary', exist_ok=True)
    kstars_binary('kstars_binary/namedstars.dat', 'kstars_binary/starnames.dat')
