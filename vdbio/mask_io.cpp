#include "vdbio/mask_io.h"

#include "core/base/errors.h"

#include <nifti1_io.h>
#include <zlib.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>

namespace dmap {
namespace {

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return s;
}

/// Largest voxel count per axis we accept from a header (beyond it the header is corrupt
/// or the request absurd; 2^20 also keeps every index product within 64 bits).
constexpr double kMaxAxisVoxels = 1 << 20;
/// Voxel spacings accepted (world units), and the largest ratio between two axes'.
constexpr double kMinSpacing = 1e-6, kMaxSpacing = 1e6, kMaxAnisotropy = 100;

enum class Scalar { U8, I8, U16, I16, U32, I32, F32, F64, I64, U64 };
size_t scalarBytes(Scalar t) {
    switch (t) {
    case Scalar::U8: case Scalar::I8: return 1;
    case Scalar::U16: case Scalar::I16: return 2;
    case Scalar::U32: case Scalar::I32: case Scalar::F32: return 4;
    default: return 8;
    }
}

void checkDims(const std::filesystem::path& p, const std::array<double, 3>& d, size_t bytesPerVoxel) {
    for (int a = 0; a < 3; ++a)
        if (!(d[size_t(a)] >= 1 && d[size_t(a)] <= kMaxAxisVoxels)) {
            std::ostringstream s;
            s << p.string() << ": the header claims " << d[size_t(a)] << " voxels along axis " << a
              << "; valid: 1 to " << kMaxAxisVoxels;
            throw UserError(s.str());
        }
    const double voxels = d[0] * d[1] * d[2];
    // raw data + float values + the net's cube index and masks (~ 4 + 4 + 6 bytes a voxel)
    checkMemoryBudget(voxels * (double(bytesPerVoxel) + 14.0),
                      p.string() + " (" + std::to_string(int64_t(d[0])) + "x" + std::to_string(int64_t(d[1])) + "x" +
                          std::to_string(int64_t(d[2])) + " voxels)",
                      "check the header's dimensions, or crop the volume");
}

/// Converts raw samples to float values, swapping bytes if needed.
void convert(const unsigned char* src, size_t n, Scalar t, bool swap, double slope, double inter, MaskVolume& v) {
    const size_t b = scalarBytes(t);
    v.values.resize(n);
    // Fast path for the common label types stored as is: every value is an integer, no
    // swap, no scaling (one branch-free loop instead of the generic one below).
    if (slope == 1.0 && inter == 0.0 && (t == Scalar::U8 || ((t == Scalar::U16 || t == Scalar::I16) && !swap))) {
        if (t == Scalar::U8) {
            for (size_t i = 0; i < n; ++i) v.values[i] = float(src[i]);
        } else if (t == Scalar::U16) {
            for (size_t i = 0; i < n; ++i) {
                uint16_t y;
                std::memcpy(&y, src + 2 * i, 2);
                v.values[i] = float(y);
            }
        } else {
            for (size_t i = 0; i < n; ++i) {
                int16_t y;
                std::memcpy(&y, src + 2 * i, 2);
                v.values[i] = float(y);
            }
        }
        v.integerValued = true;
        return;
    }
    bool integer = true;
    unsigned char tmp[8];
    for (size_t i = 0; i < n; ++i) {
        const unsigned char* p = src + i * b;
        if (swap && b > 1) {
            for (size_t k = 0; k < b; ++k) tmp[k] = p[b - 1 - k];
            p = tmp;
        }
        double x = 0;
        switch (t) {
        case Scalar::U8: x = *p; break;
        case Scalar::I8: x = double(int8_t(*p)); break;
        case Scalar::U16: { uint16_t y; std::memcpy(&y, p, 2); x = y; break; }
        case Scalar::I16: { int16_t y; std::memcpy(&y, p, 2); x = y; break; }
        case Scalar::U32: { uint32_t y; std::memcpy(&y, p, 4); x = y; break; }
        case Scalar::I32: { int32_t y; std::memcpy(&y, p, 4); x = y; break; }
        case Scalar::F32: { float y; std::memcpy(&y, p, 4); x = y; break; }
        case Scalar::F64: { double y; std::memcpy(&y, p, 8); x = y; break; }
        case Scalar::I64: { int64_t y; std::memcpy(&y, p, 8); x = double(y); break; }
        case Scalar::U64: { uint64_t y; std::memcpy(&y, p, 8); x = double(y); break; }
        }
        x = x * slope + inter;
        if (!std::isfinite(x)) x = 0; // NaN voxels count as background
        if (integer && x != std::floor(x)) integer = false;
        v.values[i] = float(x);
    }
    v.integerValued = integer;
}

bool hostIsLittleEndian() {
    const uint16_t x = 1;
    unsigned char c;
    std::memcpy(&c, &x, 1);
    return c == 1;
}

/// A regular file's size; devices and pipes (/dev/zero, a FIFO) are refused
/// before they are opened: they have no end, or block.
uint64_t regularFileSize(const std::filesystem::path& p, const std::string& role) {
    std::error_code ec;
    const auto st = std::filesystem::status(p, ec);
    if (ec || !std::filesystem::exists(st)) throw UserError(p.string() + ": no such file" + role);
    if (!std::filesystem::is_regular_file(st))
        throw UserError(p.string() + ": not a regular file (a device, pipe or folder)" + role +
                        "; mask data must be a regular file");
    const auto size = std::filesystem::file_size(p, ec);
    if (ec) throw UserError(p.string() + ": cannot read the file size");
    return size;
}

/// The whole of a regular file (role: what it is for, for messages).
std::string readFile(const std::filesystem::path& p, const std::string& role = "") {
    const uint64_t size = regularFileSize(p, role);
    checkMemoryBudget(double(size), p.string() + ": a file of " + formatBytes(double(size)), "crop the volume");
    std::ifstream in(p, std::ios::binary);
    if (!in) throw UserError(p.string() + ": cannot open the file" + role);
    std::string s(size, '\0');
    in.read(s.data(), std::streamsize(size));
    if (size_t(in.gcount()) != size) throw UserError(p.string() + ": cannot read the file" + role);
    return s;
}

/// Inflates gzip/zlib data into exactly `expected` bytes (fewer: truncated).
std::vector<unsigned char> inflateExactly(const std::filesystem::path& p, const unsigned char* data, size_t size,
                                          size_t expected) {
    std::vector<unsigned char> out(expected);
    z_stream zs{};
    if (inflateInit2(&zs, 15 + 32) != Z_OK) throw UserError(p.string() + ": zlib initialisation failed");
    zs.next_in = const_cast<unsigned char*>(data);
    zs.avail_in = uInt(std::min<size_t>(size, 0x7fffffff));
    while (size_t(zs.total_out) < expected) {
        const size_t done = size_t(zs.total_out);
        zs.next_out = out.data() + done;
        zs.avail_out = uInt(std::min<size_t>(expected - done, 1 << 30));
        const int rc = inflate(&zs, Z_NO_FLUSH);
        if (rc == Z_STREAM_END) break;
        if (rc == Z_BUF_ERROR && zs.avail_in == 0) break; // input exhausted: truncated
        if (rc != Z_OK) {
            const std::string msg = zs.msg ? zs.msg : "zlib error";
            inflateEnd(&zs);
            throw UserError(p.string() + ": the gzip data is corrupt (" + msg + ")");
        }
    }
    size_t produced;
    produced = size_t(zs.total_out);
    inflateEnd(&zs);
    if (produced < expected) {
        std::ostringstream s;
        s << p.string() << ": the data is truncated: " << produced << " bytes after decompression, the header needs "
          << expected;
        throw UserError(s.str());
    }
    return out;
}

// ---------------------------------------------------------------------------- NIfTI

struct NiftiDeleter {
    void operator()(nifti_image* n) const { nifti_image_free(n); }
};

MaskVolume readNifti(const std::filesystem::path& p) {
    nifti_set_debug_level(0);
    std::unique_ptr<nifti_image, NiftiDeleter> nim(nifti_image_read(p.c_str(), 0));
    if (!nim) throw UserError(p.string() + ": not a readable NIfTI-1 file (header missing or corrupt)");
    for (int d = 4; d <= nim->dim[0] && d <= 7; ++d)
        if (nim->dim[d] > 1) {
            std::ostringstream s;
            s << p.string() << ": a " << nim->dim[0] << "-D image with " << nim->dim[d]
              << " samples along dimension " << d << "; dmap reads 3-D masks (one volume)";
            throw UserError(s.str());
        }
    Scalar t;
    switch (nim->datatype) {
    case DT_UINT8: t = Scalar::U8; break;
    case DT_INT8: t = Scalar::I8; break;
    case DT_UINT16: t = Scalar::U16; break;
    case DT_INT16: t = Scalar::I16; break;
    case DT_UINT32: t = Scalar::U32; break;
    case DT_INT32: t = Scalar::I32; break;
    case DT_FLOAT32: t = Scalar::F32; break;
    case DT_FLOAT64: t = Scalar::F64; break;
    case DT_INT64: t = Scalar::I64; break;
    case DT_UINT64: t = Scalar::U64; break;
    default:
        throw UserError(p.string() + ": NIfTI datatype " + std::string(nifti_datatype_string(nim->datatype)) +
                        " is not a scalar mask type; valid: (u)int8/16/32/64, float32, float64");
    }
    const std::array<double, 3> d{double(std::max(nim->nx, 1)), double(nim->dim[0] >= 2 ? nim->ny : 1),
                                  double(nim->dim[0] >= 3 ? nim->nz : 1)};
    if (nim->nx < 1 || (nim->dim[0] >= 2 && nim->ny < 1) || (nim->dim[0] >= 3 && nim->nz < 1))
        throw UserError(p.string() + ": the NIfTI header has a dimension below 1");
    checkDims(p, d, scalarBytes(t));
    // The data read here, not by nifti_image_load: libnifti zero-fills what a short
    // file lacks (also a truncated .nii.gz) and reports success.
    const size_t n = size_t(d[0]) * size_t(d[1]) * size_t(d[2]);
    const size_t bytes = n * scalarBytes(t);
    if (nim->iname_offset < 0 || size_t(nim->nbyper) != scalarBytes(t))
        throw UserError(p.string() + ": the NIfTI header's data offset or value size is invalid");
    const std::filesystem::path img = nim->iname ? std::filesystem::path(nim->iname) : p;
    const size_t offset = size_t(nim->iname_offset);
    std::string raw;
    std::vector<unsigned char> inflated;
    const unsigned char* data = nullptr;
    if (nifti_is_gzfile(img.c_str())) {
        raw = readFile(img);
        inflated = inflateExactly(p, reinterpret_cast<const unsigned char*>(raw.data()), raw.size(), offset + bytes);
        data = inflated.data() + offset;
    } else {
        const uint64_t size = regularFileSize(img, "");
        if (size < offset + bytes) {
            std::ostringstream s;
            s << p.string() << ": the data is truncated: the file has " << size << " bytes, the header needs " << offset + bytes
              << " (" << bytes << " bytes of voxels from byte " << offset << ")";
            throw UserError(s.str());
        }
        raw = readFile(img);
        data = reinterpret_cast<const unsigned char*>(raw.data()) + offset;
    }
    MaskVolume v;
    v.dims = {int(d[0]), int(d[1]), int(d[2])};
    const bool scaled = nim->scl_slope != 0.0f && std::isfinite(nim->scl_slope) && std::isfinite(nim->scl_inter) &&
                        !(nim->scl_slope == 1.0f && nim->scl_inter == 0.0f);
    convert(data, n, t, scalarBytes(t) > 1 && nim->byteorder != nifti_short_order(), scaled ? nim->scl_slope : 1.0,
            scaled ? nim->scl_inter : 0.0, v);
    const mat44* m = nullptr;
    if (nim->sform_code > 0) m = &nim->sto_xyz;
    else if (nim->qform_code > 0) m = &nim->qto_xyz;
    if (m)
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c)
                if (!std::isfinite(m->m[r][c]))
                    throw UserError(p.string() + ": the NIfTI " + (nim->sform_code > 0 ? "sform" : "qform") +
                                    " matrix has a non-finite entry (row " + std::to_string(r) + ", column " +
                                    std::to_string(c) + "); every entry must be a finite number");
    if (m) {
        for (int r = 0; r < 3; ++r) {
            for (int c = 0; c < 3; ++c) v.axes(r, c) = m->m[r][c];
            v.origin[r] = m->m[r][3];
        }
    } else {
        v.axes = Mat3d::identity();
        for (int a = 0; a < 3; ++a) {
            // 0 is what writers leave when the spacing is unknown: read as 1. A
            // negative or non-finite spacing is damage.
            const double d = nim->pixdim[a + 1];
            if (!std::isfinite(d) || d < 0)
                throw UserError(p.string() + ": pixdim[" + std::to_string(a + 1) + "] is " + std::to_string(d) +
                                "; valid: a finite voxel spacing > 0 (0 reads as 1)");
            v.axes(a, a) = d > 0 ? d : 1.0;
        }
    }
    v.format = std::string("NIfTI-1 ") + nifti_datatype_string(nim->datatype) +
               (nim->sform_code > 0 ? " (sform)" : nim->qform_code > 0 ? " (qform)" : " (pixdim)");
    return v;
}

// ---------------------------------------------------------------------------- NRRD

std::string trim(const std::string& s) {
    const size_t a = s.find_first_not_of(" \t\r");
    if (a == std::string::npos) return "";
    return s.substr(a, s.find_last_not_of(" \t\r") - a + 1);
}

std::vector<double> numbers(const std::string& s) {
    std::vector<double> out;
    std::string t = s;
    for (char& c : t)
        if (c == '(' || c == ')' || c == ',') c = ' ';
    std::istringstream in(t);
    std::string w;
    while (in >> w) {
        if (w == "none") {
            out.push_back(std::nan(""));
            continue;
        }
        try {
            out.push_back(std::stod(w));
        } catch (const std::exception&) {
            out.push_back(std::nan(""));
        }
    }
    return out;
}

MaskVolume readNrrd(const std::filesystem::path& p) {
    const std::string file = readFile(p);
    if (file.compare(0, 4, "NRRD") != 0) throw UserError(p.string() + ": not an NRRD file (no \"NRRD000X\" magic line)");
    size_t pos = file.find('\n');
    if (pos == std::string::npos) throw UserError(p.string() + ": the NRRD header is incomplete");
    ++pos;
    std::string type, encoding = "raw", endian = "little", dataFile, space;
    int dimension = 0;
    std::vector<double> sizes, spacings, origin;
    std::vector<std::vector<double>> directions;
    long lineSkip = 0, byteSkip = 0;
    while (pos < file.size()) {
        const size_t end = file.find('\n', pos);
        std::string line = file.substr(pos, end == std::string::npos ? std::string::npos : end - pos);
        pos = end == std::string::npos ? file.size() : end + 1;
        line = trim(line);
        if (line.empty()) break; // end of the header; attached data follows
        if (line[0] == '#') continue;
        if (line.find(":=") != std::string::npos) continue; // key/value pairs
        const size_t colon = line.find(':');
        if (colon == std::string::npos) throw UserError(p.string() + ": malformed NRRD header line \"" + line + "\"");
        const std::string key = lower(trim(line.substr(0, colon)));
        const std::string val = trim(line.substr(colon + 1));
        if (key == "type") type = lower(val);
        else if (key == "dimension") dimension = std::atoi(val.c_str());
        else if (key == "sizes") sizes = numbers(val);
        else if (key == "spacings") spacings = numbers(val);
        else if (key == "encoding") encoding = lower(val);
        else if (key == "endian") endian = lower(val);
        else if (key == "space origin") origin = numbers(val);
        else if (key == "space") space = lower(val);
        else if (key == "line skip" || key == "lineskip") lineSkip = std::atol(val.c_str());
        else if (key == "byte skip" || key == "byteskip") byteSkip = std::atol(val.c_str());
        else if (key == "data file" || key == "datafile") dataFile = val;
        else if (key == "space directions") {
            std::istringstream in(val);
            std::string w;
            while (in >> w) directions.push_back(numbers(w));
        }
    }
    if (dimension != 3 || sizes.size() != 3)
        throw UserError(p.string() + ": NRRD dimension " + std::to_string(dimension) + "; dmap reads 3-D masks (dimension: 3, three sizes)");
    Scalar t;
    const std::string ty = type;
    if (ty == "uchar" || ty == "unsigned char" || ty == "uint8" || ty == "uint8_t") t = Scalar::U8;
    else if (ty == "signed char" || ty == "int8" || ty == "int8_t") t = Scalar::I8;
    else if (ty == "ushort" || ty == "unsigned short" || ty == "unsigned short int" || ty == "uint16" || ty == "uint16_t") t = Scalar::U16;
    else if (ty == "short" || ty == "short int" || ty == "signed short" || ty == "signed short int" || ty == "int16" || ty == "int16_t") t = Scalar::I16;
    else if (ty == "uint" || ty == "unsigned int" || ty == "uint32" || ty == "uint32_t") t = Scalar::U32;
    else if (ty == "int" || ty == "signed int" || ty == "int32" || ty == "int32_t") t = Scalar::I32;
    else if (ty == "float") t = Scalar::F32;
    else if (ty == "double") t = Scalar::F64;
    else if (ty == "longlong" || ty == "long long" || ty == "int64" || ty == "int64_t") t = Scalar::I64;
    else if (ty == "ulonglong" || ty == "unsigned long long" || ty == "uint64" || ty == "uint64_t") t = Scalar::U64;
    else throw UserError(p.string() + ": NRRD type \"" + type + "\" is not supported; valid: (u)int8/16/32/64, float, double");
    if (encoding != "raw" && encoding != "gzip" && encoding != "gz")
        throw UserError(p.string() + ": NRRD encoding \"" + encoding + "\" is not supported; valid: raw, gzip");
    if (lineSkip != 0) throw UserError(p.string() + ": NRRD \"line skip\" is not supported");
    const std::array<double, 3> d{sizes[0], sizes[1], sizes[2]};
    checkDims(p, d, scalarBytes(t));
    const size_t n = size_t(d[0]) * size_t(d[1]) * size_t(d[2]);
    const size_t bytes = n * scalarBytes(t);

    std::string detached;
    const unsigned char* data;
    size_t avail;
    if (!dataFile.empty()) {
        if (dataFile == "LIST" || dataFile.find('%') != std::string::npos)
            throw UserError(p.string() + ": NRRD multi-file data (\"data file: LIST\" or a pattern) is not supported");
        std::filesystem::path df = dataFile;
        if (df.is_relative()) df = p.parent_path() / df;
        detached = readFile(df, " (the data file of " + p.string() + ")");
        data = reinterpret_cast<const unsigned char*>(detached.data());
        avail = detached.size();
    } else {
        if (lower(p.extension().string()) == ".nhdr")
            throw UserError(p.string() + ": a .nhdr header needs a \"data file:\" line");
        data = reinterpret_cast<const unsigned char*>(file.data()) + pos;
        avail = file.size() - pos;
    }
    std::vector<unsigned char> inflated;
    if (encoding == "raw") {
        size_t skip = byteSkip >= 0 ? size_t(byteSkip) : (avail >= bytes ? avail - bytes : 0);
        if (skip > avail || avail - skip < bytes) {
            std::ostringstream s;
            s << p.string() << ": the data is truncated: " << (avail > skip ? avail - skip : 0)
              << " bytes, the header needs " << bytes;
            throw UserError(s.str());
        }
        data += skip;
    } else {
        inflated = inflateExactly(p, data, avail, bytes);
        data = inflated.data();
    }
    MaskVolume v;
    v.dims = {int(d[0]), int(d[1]), int(d[2])};
    const bool fileLittle = endian != "big";
    convert(data, n, t, scalarBytes(t) > 1 && fileLittle != hostIsLittleEndian(), 1.0, 0.0, v);
    v.axes = Mat3d::identity();
    v.origin = Vec3d(0.0);
    if (directions.size() == 3 && directions[0].size() == 3 && directions[1].size() == 3 && directions[2].size() == 3) {
        for (int c = 0; c < 3; ++c)
            for (int r = 0; r < 3; ++r) {
                if (!std::isfinite(directions[size_t(c)][size_t(r)]))
                    throw UserError(p.string() + ": NRRD \"space directions\" has a non-numeric entry");
                v.axes(r, c) = directions[size_t(c)][size_t(r)];
            }
        if (origin.size() == 3)
            for (int a = 0; a < 3; ++a) v.origin[a] = std::isfinite(origin[size_t(a)]) ? origin[size_t(a)] : 0.0;
    } else if (spacings.size() == 3) {
        for (int a = 0; a < 3; ++a) { // NRRD writes "nan" for an unknown spacing: read as 1
            const double d = spacings[size_t(a)];
            if (std::isfinite(d) && d <= 0)
                throw UserError(p.string() + ": spacings[" + std::to_string(a) + "] is " + std::to_string(d) +
                                "; valid: a voxel spacing > 0 (or nan: unknown, read as 1)");
            v.axes(a, a) = std::isfinite(d) ? d : 1.0;
        }
    }
    // NIfTI's world is RAS (x to the right, y anterior, z superior): NRRD's other
    // anatomical spaces are turned into it, so a label map lands in the same place
    // whichever of the two formats holds it.
    std::string frame;
    if (!space.empty()) {
        int flip = -1; // bit 0: negate x, bit 1: negate y
        if (space == "right-anterior-superior" || space == "ras" || space == "scanner-xyz" || space == "3d-right-handed") flip = 0;
        else if (space == "left-posterior-superior" || space == "lps") flip = 3;
        else if (space == "left-anterior-superior" || space == "las") flip = 1;
        else if (space == "3d-left-handed") flip = 0; // no anatomy to map: the coordinates as given
        if (flip < 0)
            throw UserError(p.string() + ": NRRD space \"" + space + "\" is not supported for a 3-D mask; valid: "
                            "right-anterior-superior (RAS), left-posterior-superior (LPS), left-anterior-superior (LAS), "
                            "scanner-xyz, 3D-right-handed, 3D-left-handed");
        for (int a = 0; a < 2; ++a)
            if (flip >> a & 1) {
                for (int c = 0; c < 3; ++c) v.axes(a, c) = -v.axes(a, c);
                v.origin[a] = -v.origin[a];
            }
        if (flip == 3) frame = ", LPS turned RAS";
        else if (flip == 1) frame = ", LAS turned RAS";
    }
    v.format = "NRRD " + type + " (" + encoding + frame + ")";
    return v;
}

// ---------------------------------------------------------------------------- raw

MaskVolume readRaw(const std::filesystem::path& p, const MaskSource& src) {
    if (src.rawDims[0] <= 0 || src.rawDims[1] <= 0 || src.rawDims[2] <= 0)
        throw UserError(p.string() + ": a raw volume needs --dims X,Y,Z (and --spacing SX,SY,SZ, --type u8|u16|f32)");
    Scalar t;
    if (src.rawType == "u8") t = Scalar::U8;
    else if (src.rawType == "u16") t = Scalar::U16;
    else if (src.rawType == "f32") t = Scalar::F32;
    else throw UserError("--type \"" + src.rawType + "\" is unknown; valid: u8, u16, f32");
    const std::array<double, 3> d{double(src.rawDims[0]), double(src.rawDims[1]), double(src.rawDims[2])};
    checkDims(p, d, scalarBytes(t));
    const size_t n = size_t(d[0]) * size_t(d[1]) * size_t(d[2]);
    const size_t bytes = n * scalarBytes(t);
    std::error_code ec;
    const bool gz = lower(p.extension().string()) == ".gz";
    if (!gz) {
        const auto size = std::filesystem::file_size(p, ec);
        if (ec) throw UserError(p.string() + ": cannot read the file size");
        if (size != bytes) {
            std::ostringstream s;
            s << p.string() << ": the file has " << size << " bytes but --dims " << src.rawDims[0] << "," << src.rawDims[1]
              << "," << src.rawDims[2] << " --type " << src.rawType << " needs exactly " << bytes;
            throw UserError(s.str());
        }
    }
    const std::string file = readFile(p);
    std::vector<unsigned char> inflated;
    const unsigned char* data = reinterpret_cast<const unsigned char*>(file.data());
    if (gz) {
        inflated = inflateExactly(p, data, file.size(), bytes);
        data = inflated.data();
    }
    MaskVolume v;
    v.dims = {src.rawDims[0], src.rawDims[1], src.rawDims[2]};
    convert(data, n, t, false, 1.0, 0.0, v);
    v.axes = Mat3d::identity();
    for (int a = 0; a < 3; ++a) v.axes(a, a) = src.rawSpacing[a];
    v.format = "raw " + src.rawType;
    return v;
}

} // namespace

MaskVolume readMaskVolume(const MaskSource& src) {
    const std::filesystem::path& p = src.path;
    std::error_code ec;
    regularFileSize(p, ""); // (a FIFO or device is refused before it is opened)
    std::string ext = lower(p.extension().string());
    if (ext == ".gz") ext = lower(p.stem().extension().string()) + ext;
    MaskVolume v;
    if (ext == ".nii" || ext == ".nii.gz") v = readNifti(p);
    else if (ext == ".nrrd" || ext == ".nhdr") v = readNrrd(p);
    else if (ext == ".raw" || ext == ".raw.gz") v = readRaw(p, src);
    else throw UserError(p.string() + ": unknown mask type \"" + ext + "\"; valid: .nii, .nii.gz, .nrrd, .nhdr, .raw, .raw.gz");
    for (int a = 0; a < 3; ++a) {
        const Vec3d col(v.axes(0, a), v.axes(1, a), v.axes(2, a));
        if (!(col.length() > 0) || !std::isfinite(col.length()))
            throw UserError(p.string() + ": the voxel spacing along axis " + std::to_string(a) + " is zero or not finite");
    }
    if (!(std::abs(v.axes.det()) > 0)) throw UserError(p.string() + ": the voxel axes are degenerate (zero volume)");
    // Spacings: each in a sane range, and alike enough that the grid (voxels of the
    // smallest spacing) is not many times longer than the volume along an axis.
    double lo = 0, hi = 0;
    for (int a = 0; a < 3; ++a) {
        const double sp = Vec3d(v.axes(0, a), v.axes(1, a), v.axes(2, a)).length();
        if (sp < kMinSpacing || sp > kMaxSpacing) {
            std::ostringstream s;
            s << p.string() << ": the voxel spacing along axis " << a << " is " << sp << "; valid: " << kMinSpacing << " to "
              << kMaxSpacing << " world units";
            throw UserError(s.str());
        }
        lo = a == 0 ? sp : std::min(lo, sp);
        hi = std::max(hi, sp);
    }
    if (hi > kMaxAnisotropy * lo) {
        std::ostringstream s;
        s << p.string() << ": the voxel spacings differ by a factor of " << hi / lo << " (from " << lo << " to " << hi
          << "); valid: at most " << kMaxAnisotropy << " (the grid's voxels take the smallest spacing)";
        throw UserError(s.str());
    }
    for (int a = 0; a < 3; ++a) {
        const double sp = Vec3d(v.axes(0, a), v.axes(1, a), v.axes(2, a)).length();
        if (double(v.dims[size_t(a)]) * sp / lo > kMaxAxisVoxels) {
            std::ostringstream s;
            s << p.string() << ": resampled to its smallest spacing " << lo << ", the volume spans "
              << double(v.dims[size_t(a)]) * sp / lo << " voxels along axis " << a << "; valid: at most " << kMaxAxisVoxels;
            throw UserError(s.str());
        }
    }
    if (!(std::isfinite(v.origin[0]) && std::isfinite(v.origin[1]) && std::isfinite(v.origin[2])))
        throw UserError(p.string() + ": the volume's origin is not finite");
    return v;
}

} // namespace dmap
