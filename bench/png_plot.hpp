// A small raster plotter for the benchmark report: RGB canvas, lines, markers, a 3x5 bitmap font,
// log or linear axes, and a PNG writer (zlib). No dependency beyond zlib; bench-only code.
#pragma once
#include <zlib.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace plateau::bench {

struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
};

class Canvas {
 public:
  Canvas(int w, int h, Rgb bg = {255, 255, 255}) : w_(w), h_(h), px_(std::size_t(w) * h, bg) {}
  int width() const { return w_; }
  int height() const { return h_; }

  void set(int x, int y, Rgb c) {
    if (x >= 0 && y >= 0 && x < w_ && y < h_) px_[std::size_t(y) * w_ + x] = c;
  }
  void rect(int x0, int y0, int x1, int y1, Rgb c) {
    for (int y = std::min(y0, y1); y <= std::max(y0, y1); ++y)
      for (int x = std::min(x0, x1); x <= std::max(x0, x1); ++x) set(x, y, c);
  }
  void line(double x0, double y0, double x1, double y1, Rgb c, int thick = 1) {
    const int steps = int(std::max(std::abs(x1 - x0), std::abs(y1 - y0))) + 1;
    for (int i = 0; i <= steps; ++i) {
      const double t = double(i) / steps;
      const int x = int(std::lround(x0 + t * (x1 - x0))), y = int(std::lround(y0 + t * (y1 - y0)));
      const int r = thick / 2;
      rect(x - r, y - r, x - r + thick - 1, y - r + thick - 1, c);
    }
  }
  void dashed(double x0, double y0, double x1, double y1, Rgb c) {
    const double len = std::hypot(x1 - x0, y1 - y0);
    for (double s = 0; s < len; s += 8) {
      const double e = std::min(len, s + 4);
      line(x0 + (x1 - x0) * s / len, y0 + (y1 - y0) * s / len, x0 + (x1 - x0) * e / len,
           y0 + (y1 - y0) * e / len, c);
    }
  }
  void marker(double x, double y, Rgb c, int shape) {
    const int xi = int(std::lround(x)), yi = int(std::lround(y));
    if (shape == 0) rect(xi - 3, yi - 3, xi + 3, yi + 3, c);
    if (shape == 1)
      for (int d = -4; d <= 4; ++d) {
        rect(xi + d, yi + d, xi + d + 1, yi + d + 1, c);
        rect(xi + d, yi - d, xi + d + 1, yi - d + 1, c);
      }
    if (shape == 2)
      for (int d = 0; d <= 4; ++d) rect(xi - d, yi - 4 + 2 * d, xi + d, yi - 3 + 2 * d, c);
    if (shape >= 3)
      for (int d = -4; d <= 4; ++d) {
        set(xi + d, yi - 4, c), set(xi + d, yi + 4, c), set(xi - 4, yi + d, c), set(xi + 4, yi + d, c);
        set(xi + d, yi - 3, c), set(xi + d, yi + 3, c), set(xi - 3, yi + d, c), set(xi + 3, yi + d, c);
      }
  }
  /// Text in a 3x5 font scaled by `scale` (upper case; unknown characters are blank).
  /// Returns the width drawn. `vertical` draws bottom-to-top.
  int text(int x, int y, const std::string& s, Rgb c, int scale = 2, bool vertical = false) {
    int pos = 0;
    for (char ch : s) {
      const std::array<const char*, 5>* g = glyph(ch);
      if (g)
        for (int row = 0; row < 5; ++row)
          for (int col = 0; col < 3; ++col)
            if ((*g)[row][col] == '1')
              for (int a = 0; a < scale; ++a)
                for (int b = 0; b < scale; ++b) {
                  const int gx = pos + col * scale + a, gy = row * scale + b;
                  if (vertical) set(x + gy, y - gx, c);
                  else set(x + gx, y + gy, c);
                }
      pos += 4 * scale;
    }
    return pos;
  }
  static int text_width(const std::string& s, int scale = 2) { return int(s.size()) * 4 * scale; }

  bool write_png(const std::string& path) const {
    std::vector<unsigned char> raw;
    raw.reserve(std::size_t(h_) * (w_ * 3 + 1));
    for (int y = 0; y < h_; ++y) {
      raw.push_back(0);
      for (int x = 0; x < w_; ++x) {
        const Rgb& c = px_[std::size_t(y) * w_ + x];
        raw.push_back(c.r), raw.push_back(c.g), raw.push_back(c.b);
      }
    }
    uLongf zlen = compressBound(uLong(raw.size()));
    std::vector<unsigned char> z(zlen);
    if (compress2(z.data(), &zlen, raw.data(), uLong(raw.size()), 9) != Z_OK) return false;
    z.resize(zlen);
    std::FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return false;
    static const unsigned char sig[8] = {137, 80, 78, 71, 13, 10, 26, 10};
    std::fwrite(sig, 1, 8, f);
    std::vector<unsigned char> ihdr;
    put32(ihdr, std::uint32_t(w_)), put32(ihdr, std::uint32_t(h_));
    ihdr.insert(ihdr.end(), {8, 2, 0, 0, 0});  // 8-bit RGB, deflate, no filter, no interlace
    chunk(f, "IHDR", ihdr);
    chunk(f, "IDAT", z);
    chunk(f, "IEND", {});
    return std::fclose(f) == 0;
  }

 private:
  static void put32(std::vector<unsigned char>& v, std::uint32_t x) {
    for (int s = 24; s >= 0; s -= 8) v.push_back(static_cast<unsigned char>(x >> s));
  }
  static void chunk(std::FILE* f, const char* type, const std::vector<unsigned char>& data) {
    std::vector<unsigned char> len;
    put32(len, std::uint32_t(data.size()));
    std::fwrite(len.data(), 1, 4, f);
    std::vector<unsigned char> body(type, type + 4);
    body.insert(body.end(), data.begin(), data.end());
    std::fwrite(body.data(), 1, body.size(), f);
    std::vector<unsigned char> crc;
    put32(crc, std::uint32_t(crc32(0L, body.data(), uInt(body.size()))));
    std::fwrite(crc.data(), 1, 4, f);
  }
  static const std::array<const char*, 5>* glyph(char ch) {
    struct G { char c; std::array<const char*, 5> rows; };
    static const G font[] = {
        {'0', {"111", "101", "101", "101", "111"}}, {'1', {"010", "110", "010", "010", "111"}},
        {'2', {"111", "001", "111", "100", "111"}}, {'3', {"111", "001", "111", "001", "111"}},
        {'4', {"101", "101", "111", "001", "001"}}, {'5', {"111", "100", "111", "001", "111"}},
        {'6', {"111", "100", "111", "101", "111"}}, {'7', {"111", "001", "010", "010", "010"}},
        {'8', {"111", "101", "111", "101", "111"}}, {'9', {"111", "101", "111", "001", "111"}},
        {'A', {"010", "101", "111", "101", "101"}}, {'B', {"110", "101", "110", "101", "110"}},
        {'C', {"011", "100", "100", "100", "011"}}, {'D', {"110", "101", "101", "101", "110"}},
        {'E', {"111", "100", "110", "100", "111"}}, {'F', {"111", "100", "110", "100", "100"}},
        {'G', {"011", "100", "101", "101", "011"}}, {'H', {"101", "101", "111", "101", "101"}},
        {'I', {"111", "010", "010", "010", "111"}}, {'J', {"001", "001", "001", "101", "010"}},
        {'K', {"101", "101", "110", "101", "101"}}, {'L', {"100", "100", "100", "100", "111"}},
        {'M', {"101", "111", "111", "101", "101"}}, {'N', {"110", "101", "101", "101", "101"}},
        {'O', {"010", "101", "101", "101", "010"}}, {'P', {"110", "101", "110", "100", "100"}},
        {'Q', {"010", "101", "101", "110", "011"}}, {'R', {"110", "101", "110", "101", "101"}},
        {'S', {"011", "100", "010", "001", "110"}}, {'T', {"111", "010", "010", "010", "010"}},
        {'U', {"101", "101", "101", "101", "111"}}, {'V', {"101", "101", "101", "101", "010"}},
        {'W', {"101", "101", "111", "111", "101"}}, {'X', {"101", "101", "010", "101", "101"}},
        {'Y', {"101", "101", "010", "010", "010"}}, {'Z', {"111", "001", "010", "100", "111"}},
        {'.', {"000", "000", "000", "000", "010"}}, {'-', {"000", "000", "111", "000", "000"}},
        {'+', {"000", "010", "111", "010", "000"}}, {'=', {"000", "111", "000", "111", "000"}},
        {'(', {"001", "010", "010", "010", "001"}}, {')', {"100", "010", "010", "010", "100"}},
        {'/', {"001", "001", "010", "100", "100"}}, {':', {"000", "010", "000", "010", "000"}},
        {'%', {"101", "001", "010", "100", "101"}}, {'<', {"001", "010", "100", "010", "001"}},
        {'>', {"100", "010", "001", "010", "100"}}, {',', {"000", "000", "000", "010", "100"}},
        {'_', {"000", "000", "000", "000", "111"}}, {'^', {"010", "101", "000", "000", "000"}},
    };
    const char up = (ch >= 'a' && ch <= 'z') ? char(ch - 'a' + 'A') : ch;
    for (const G& g : font)
      if (g.c == up) return &g.rows;
    return nullptr;
  }

  int w_, h_;
  std::vector<Rgb> px_;
};

/// One plot panel inside a canvas: data ranges, optional log axes, ticks and a title.
class Panel {
 public:
  Panel(Canvas& c, int x, int y, int w, int h, double x0, double x1, double y0, double y1,
        bool logx, bool logy)
      : c_(c), x_(x), y_(y), w_(w), h_(h), x0_(x0), x1_(x1), y0_(y0), y1_(y1), logx_(logx), logy_(logy) {}

  double px(double v) const { return x_ + w_ * frac(v, x0_, x1_, logx_); }
  double py(double v) const { return y_ + h_ - h_ * frac(v, y0_, y1_, logy_); }
  bool inside(double vx, double vy) const {
    return std::isfinite(vx) && std::isfinite(vy) && (!logx_ || vx > 0) && (!logy_ || vy > 0);
  }

  void frame(const std::string& title, const std::string& xlabel, const std::string& ylabel) {
    const Rgb grid{225, 225, 225}, ink{40, 40, 40};
    ticks(true, grid, ink);
    ticks(false, grid, ink);
    c_.line(x_, y_, x_ + w_, y_, ink), c_.line(x_, y_ + h_, x_ + w_, y_ + h_, ink);
    c_.line(x_, y_, x_, y_ + h_, ink), c_.line(x_ + w_, y_, x_ + w_, y_ + h_, ink);
    c_.text(x_ + (w_ - Canvas::text_width(title)) / 2, y_ - 16, title, ink);
    c_.text(x_ + (w_ - Canvas::text_width(xlabel)) / 2, y_ + h_ + 22, xlabel, ink);
    c_.text(x_ - 58, y_ + (h_ + Canvas::text_width(ylabel)) / 2, ylabel, ink, 2, true);
  }

  void series(const std::vector<double>& xs, const std::vector<double>& ys, Rgb col, int shape,
              bool dashed_line = false) {
    double lx = 0, ly = 0;
    bool have = false;
    for (std::size_t i = 0; i < xs.size(); ++i) {
      if (!inside(xs[i], ys[i])) { have = false; continue; }
      const double X = px(clampx(xs[i])), Y = py(clampy(ys[i]));
      if (have) dashed_line ? c_.dashed(lx, ly, X, Y, col) : c_.line(lx, ly, X, Y, col, 2);
      c_.marker(X, Y, col, shape);
      lx = X, ly = Y, have = true;
    }
  }
  /// A step outline of a histogram with bin edges `edges` (size bins + 1).
  void steps(const std::vector<double>& edges, const std::vector<double>& vals, Rgb col) {
    double prev = py(y0_);
    for (std::size_t b = 0; b + 1 < edges.size(); ++b) {
      const double Y = py(clampy(vals[b]));
      c_.line(px(edges[b]), prev, px(edges[b]), Y, col, 2);
      c_.line(px(edges[b]), Y, px(edges[b + 1]), Y, col, 2);
      prev = Y;
    }
    c_.line(px(edges.back()), prev, px(edges.back()), py(y0_), col, 2);
  }
  void vline(double v, Rgb col) { c_.dashed(px(v), y_, px(v), y_ + h_, col); }

 private:
  static double frac(double v, double a, double b, bool lg) {
    return lg ? (std::log10(v) - std::log10(a)) / (std::log10(b) - std::log10(a)) : (v - a) / (b - a);
  }
  double clampx(double v) const { return std::clamp(v, std::min(x0_, x1_), std::max(x0_, x1_)); }
  double clampy(double v) const { return std::clamp(v, std::min(y0_, y1_), std::max(y0_, y1_)); }
  static std::string num(double v) {
    char b[32];
    if (v != 0 && (std::abs(v) < 1e-2 || std::abs(v) >= 1e5)) std::snprintf(b, sizeof b, "%.0e", v);
    else std::snprintf(b, sizeof b, "%g", v);
    return b;
  }
  void ticks(bool xaxis, Rgb grid, Rgb ink) {
    const double a = xaxis ? x0_ : y0_, b = xaxis ? x1_ : y1_;
    const bool lg = xaxis ? logx_ : logy_;
    std::vector<double> t;
    if (lg) {
      for (int e = int(std::floor(std::log10(a))); e <= int(std::ceil(std::log10(b))); ++e)
        for (int m : {1, 2, 5}) {
          const double v = m * std::pow(10.0, e);
          if (v >= a * 0.999 && v <= b * 1.001) t.push_back(v);
        }
    } else {
      const double raw = (b - a) / 6, mag = std::pow(10.0, std::floor(std::log10(raw)));
      const double step = raw / mag < 2 ? 2 * mag : raw / mag < 5 ? 5 * mag : 10 * mag;
      for (double v = std::ceil(a / step) * step; v <= b + 1e-9 * step; v += step) t.push_back(v);
    }
    for (double v : t) {
      if (xaxis) {
        const double X = px(v);
        c_.line(X, y_, X, y_ + h_, grid);
        const std::string s = num(v);
        c_.text(int(X) - Canvas::text_width(s) / 2, y_ + h_ + 6, s, ink);
      } else {
        const double Y = py(v);
        c_.line(x_, Y, x_ + w_, Y, grid);
        const std::string s = num(v);
        c_.text(x_ - 6 - Canvas::text_width(s), int(Y) - 5, s, ink);
      }
    }
  }

  Canvas& c_;
  int x_, y_, w_, h_;
  double x0_, x1_, y0_, y1_;
  bool logx_, logy_;
};

}  // namespace plateau::bench
