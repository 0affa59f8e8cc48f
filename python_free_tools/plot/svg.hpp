// Small SVG charts written by the tools (no plotting library): line charts with error bars (cost vs
// K, latency vs K), x-y path plots (driving scenes, cart-pole candidates) and heatmaps (argmin
// frequency). Each writer also saves the numbers as CSV beside the picture (same path, .csv).
#pragma once

#include <string>
#include <vector>

namespace miso::plot {

struct Series {
  std::string name;          //!< legend text; empty: no legend entry
  std::vector<double> x, y;
  std::vector<double> err;   //!< optional: +- error bar per point
  std::string color;         //!< optional: CSS color; default from the palette
  bool dashed = false;
  bool markers = true;
};

struct LineChart {
  std::string title, xlabel, ylabel;
  bool log_x = false, log_y = false;
  bool equal_aspect = false;  //!< for x-y paths in metres
  std::vector<Series> series;
};

struct Heatmap {
  std::string title, xlabel, ylabel;
  std::vector<std::string> row_labels, col_labels;
  std::vector<std::vector<double>> values;  //!< [row][col], shown in [0, max]
};

std::string render_svg(const LineChart& c, int width = 720, int height = 440);
std::string render_svg(const Heatmap& h, int width = 720, int height = 440);

//! Writes path (SVG) and path with .svg replaced by .csv, both atomically.
void write_chart(const std::string& path, const LineChart& c);
void write_heatmap(const std::string& path, const Heatmap& h);

}  // namespace miso::plot
