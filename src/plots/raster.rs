//! Drawing support: the font compiled into the binary, the raster
//! backend that places its glyphs, and writing a figure as PNG and SVG.

use super::*;

/// DejaVu Sans regular and bold, parsed once; registered with plotters as
/// `sans-serif` (plotters measures text with it) and used by [`Raster`]
/// to draw it.
///
/// DejaVu Sans comes from the `dejavu` crate; its licence (the Bitstream
/// Vera font licence, with DejaVu's changes in the public domain) allows
/// redistribution, embedded or not.
pub(super) struct Fonts {
    pub(super) regular: FontRef<'static>,
    pub(super) bold: FontRef<'static>,
}

pub(super) fn fonts() -> Result<&'static Fonts> {
    static FONTS: OnceLock<Option<Fonts>> = OnceLock::new();
    FONTS
        .get_or_init(|| {
            let (regular, bold) = (dejavu::sans::regular(), dejavu::sans::bold());
            plotters::style::register_font(FONT, FontStyle::Normal, regular).ok()?;
            plotters::style::register_font(FONT, FontStyle::Bold, bold).ok()?;
            Some(Fonts {
                regular: FontRef::try_from_slice(regular).ok()?,
                bold: FontRef::try_from_slice(bold).ok()?,
            })
        })
        .as_ref()
        .ok_or_else(|| anyhow!("the embedded DejaVu Sans font could not be loaded"))
}

/// Cap height of DejaVu Sans, in em (1493 / 2048 font units).
pub(super) const CAP_HEIGHT_EM: f32 = 0.729;

/// The bitmap backend, with two of its drawings redone:
/// - text, glyph by glyph with `ab_glyph`, each glyph at its pen position
///   plus its side bearing (plotters 0.3.7's own `ab_glyph` drawing drops
///   the bearing, so letters sit unevenly), digits centred on the anchor of
///   vertically centred labels;
/// - paths wider than a pixel, segment by segment (plotters fills one
///   polygon around the whole path, which leaves holes where a dense,
///   oscillating line overlaps itself).
pub(super) struct Raster<B> {
    pub(super) inner: B,
    pub(super) fonts: &'static Fonts,
}

impl<B: DrawingBackend> DrawingBackend for Raster<B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }

    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }

    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }

    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }

    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }

    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }

    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let width = style.stroke_width();
        if width <= 1 || style.color().alpha < 1.0 {
            // Thin or translucent (where overlaps would show): as plotters.
            return self.inner.draw_path(path, style);
        }
        let points: Vec<BackendCoord> = path.into_iter().collect();
        for pair in points.windows(2) {
            self.inner.draw_line(pair[0], pair[1], style)?;
        }
        // Round joins, where a miss would show.
        if let (3.., [_, inner @ .., _]) = (width, points.as_slice()) {
            for &p in inner {
                self.inner.draw_circle(p, width / 2, &style.color(), true)?;
            }
        }
        Ok(())
    }

    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }

    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }

    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }

    fn draw_text<TStyle: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &TStyle,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let color = style.color();
        if color.alpha == 0.0 {
            return Ok(());
        }
        // The box plotters laid the text out with (its width is the sum of
        // the advances and kerning, as below).
        let ((x0, y0), (x1, y1)) = style
            .layout_box(text)
            .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
        let (w, h) = (x1 - x0, y1 - y0);
        let anchor = style.anchor();
        let dx = match anchor.h_pos {
            HPos::Left => 0,
            HPos::Center => -w / 2,
            HPos::Right => -w,
        };
        let dy = match anchor.v_pos {
            VPos::Top => 0,
            VPos::Center => -h / 2,
            VPos::Bottom => -h,
        };
        let font = match style.style() {
            FontStyle::Bold => &self.fonts.bold,
            _ => &self.fonts.regular,
        };
        let scale = PxScale::from(style.size() as f32);
        let scaled = font.as_scaled(scale);
        let em = scaled.scale_factor().vertical * font.units_per_em().unwrap_or(2048.0);
        // Capitals and digits centred in the box.
        let baseline = (h as f32 + CAP_HEIGHT_EM * em) / 2.0;
        let trans = style.transform();
        let mut pixels = Vec::new();
        let mut pen = 0.0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            if let Some(p) = prev {
                pen += scaled.kern(p, id);
            }
            prev = Some(id);
            let glyph = id.with_scale_and_position(scale, ab_glyph::point(pen, baseline));
            pen += scaled.h_advance(id);
            if let Some(outline) = font.outline_glyph(glyph) {
                let b = outline.px_bounds();
                let (gx, gy) = (b.min.x as i32 + dx, b.min.y as i32 + dy);
                outline.draw(|x, y, cover| {
                    if cover > 0.0 {
                        pixels.push((gx + x as i32, gy + y as i32, cover.min(1.0)));
                    }
                });
            }
        }
        for (x, y, cover) in pixels {
            let (rx, ry) = trans.transform(x, y);
            let c = BackendColor {
                alpha: color.alpha * f64::from(cover),
                rgb: color.rgb,
            };
            self.inner.draw_pixel((pos.0 + rx, pos.1 + ry), c)?;
        }
        Ok(())
    }
}

/// A whole figure, drawn the same way into a PNG or an SVG.
pub(super) trait Drawing {
    /// Draws the figure into `root`.
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

pub(super) fn write_png(fig: &impl Drawing, fonts: &'static Fonts, path: &Path) -> Result<PathBuf> {
    let (w, h) = FIGURE_SIZE;
    let mut rgb = vec![0u8; w as usize * h as usize * 3];
    {
        let inner = BitMapBackend::with_buffer(&mut rgb, FIGURE_SIZE);
        let root = Raster { inner, fonts }.into_drawing_area();
        fig.draw(&root)
            .and_then(|()| root.present())
            .with_context(|| format!("drawing {}", path.display()))?;
    }
    let mut png_bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut png_bytes, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder
        .write_header()
        .with_context(|| format!("writing {}", path.display()))?;
    writer
        .write_image_data(&rgb)
        .and_then(|()| writer.finish())
        .with_context(|| format!("writing {}", path.display()))?;
    flexloop_files::write(path, &png_bytes)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path.to_path_buf())
}

pub(super) fn write_svg(fig: &impl Drawing, path: &Path) -> Result<PathBuf> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, FIGURE_SIZE).into_drawing_area();
        fig.draw(&root)
            .and_then(|()| root.present())
            .with_context(|| format!("drawing {}", path.display()))?;
    }
    flexloop_files::write(path, svg.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(path.to_path_buf())
}

pub(super) type DrawResult<DB> =
    Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;
pub(super) type Chart2d<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;
