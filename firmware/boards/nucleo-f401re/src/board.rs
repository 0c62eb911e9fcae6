//! The NUCLEO-F401RE as a robot controller: clocks, the pin map, and the
//! peripherals behind the `robot_drivers` drivers.
//!
//! | function | peripheral | MCU pin | NUCLEO header |
//! |---|---|---|---|
//! | left encoder A / B | TIM2 CH1 / CH2 (AF1), encoder mode | PA0 / PA1 | A0 / A1 |
//! | right encoder A / B | TIM3 CH1 / CH2 (AF2), encoder mode | PB4 / PB5 | D5 / D4 |
//! | left motor PWM | TIM4 CH3 (AF2), 20 kHz | PB8 | D15 |
//! | right motor PWM | TIM4 CH4 (AF2), 20 kHz | PB9 | D14 |
//! | left motor DIR | GPIO output | PA8 | D7 |
//! | right motor DIR | GPIO output | PC7 | D9 |
//! | camera TX → MCU RX | USART1 RX (AF7), 115200 8N1 | PA10 | D2 |
//! | camera on I2C (feature `camera-i2c`) | I2C2 SCL / SDA (AF4 / AF9), 400 kHz | PB10 / PB3 | D6 / D3 |
//! | HIL link | USART2 TX / RX (AF7), 115200 8N1 | PA2 / PA3 | ST-LINK virtual COM port (USB) |
//! | heartbeat | GPIO output | PA5 | LD2 (green LED) |
//! | wheel-speed loop and control tick | TIM5 update interrupt, 100 Hz (every 10th a control step) | — | — |
//! | watchdog | IWDG (LSI, 32 kHz), `robot.toml` `watchdog_ms` | — | — |
//!
//! The encoder timers' inputs have the digital filter `robot.rs`'s
//! `encoder_filter()` chooses (`TIMx_CCMR1` `IC1F`/`IC2F`).
//!
//! Clocks: the 16 MHz HSI through the PLL to 84 MHz (the F401's maximum);
//! APB1 at 42 MHz (its timers at 84 MHz), APB2 at 84 MHz. The HSI needs no
//! solder-bridge changes on any NUCLEO revision and is within ±1 %, ample
//! for a UART.

#[cfg(feature = "hil-link")]
use crate::ring::BlockingTx;
#[cfg(not(feature = "camera-i2c"))]
use crate::ring::RingReader;
#[cfg(any(not(feature = "camera-i2c"), feature = "hil-link"))]
use crate::ring::{drain_rx, ByteRing};
#[cfg(any(not(feature = "camera-i2c"), feature = "hil-link"))]
use core::cell::RefCell;
#[cfg(any(not(feature = "camera-i2c"), feature = "hil-link"))]
use critical_section::Mutex;
use robot_drivers::encoder::filter::IcFilter;
use robot_drivers::encoder::{EncoderConfig, QuadratureCounter, QuadratureEncoders};
use robot_drivers::motor::{DriveMotors, DutyMap, HBridge, MotorConfig, MotorConfigError};
use stm32f4xx_hal::gpio::{Output, PA5, PA8, PC7};
use stm32f4xx_hal::pac;
#[cfg(any(not(feature = "camera-i2c"), feature = "hil-link"))]
use stm32f4xx_hal::pac::interrupt;
use stm32f4xx_hal::prelude::*;
use stm32f4xx_hal::qei::{self, Qei};
use stm32f4xx_hal::rcc::Config as RccConfig;
#[cfg(any(not(feature = "camera-i2c"), feature = "hil-link"))]
use stm32f4xx_hal::serial::{self, Rx};
use stm32f4xx_hal::timer::PwmChannel;
use stm32f4xx_hal::watchdog::IndependentWatchdog;

/// The core clock, Hz.
pub const SYSCLK_HZ: u32 = 84_000_000;
/// The camera's baud rate (USART1).
#[cfg(not(feature = "camera-i2c"))]
pub const CAMERA_BAUD: u32 = 115_200;
/// The HIL link's baud rate (USART2, the ST-LINK virtual COM port).
#[cfg(feature = "hil-link")]
pub const HIL_BAUD: u32 = 115_200;
/// The motor PWM frequency (above hearing; TIM4 at 84 MHz gives 4200 duty
/// steps).
pub const PWM_HZ: u32 = 20_000;

/// Camera bytes from the USART1 interrupt: ~350 ms at 115,200 baud, so a
/// step that overruns its period by a few times loses nothing.
#[cfg(not(feature = "camera-i2c"))]
pub const CAMERA_RING: usize = 4096;
/// HIL bytes from the USART2 interrupt: more than the largest host frame.
#[cfg(feature = "hil-link")]
pub const HIL_RING: usize = 2048;

/// Camera bytes received.
#[cfg(not(feature = "camera-i2c"))]
pub static CAMERA_RX: ByteRing<CAMERA_RING> = ByteRing::new();
/// HIL link bytes received.
#[cfg(feature = "hil-link")]
pub static HIL_RX: ByteRing<HIL_RING> = ByteRing::new();

#[cfg(not(feature = "camera-i2c"))]
static CAMERA_UART: Mutex<RefCell<Option<Rx<pac::USART1, u8>>>> = Mutex::new(RefCell::new(None));
#[cfg(feature = "hil-link")]
static HIL_UART: Mutex<RefCell<Option<Rx<pac::USART2, u8>>>> = Mutex::new(RefCell::new(None));

/// The released QEI pins of a timer (kept so nobody else takes them).
type QeiPins<TIM> = (
    <TIM as stm32f4xx_hal::timer::CPin<0>>::Ch<stm32f4xx_hal::gpio::PushPull>,
    <TIM as stm32f4xx_hal::timer::CPin<1>>::Ch<stm32f4xx_hal::gpio::PushPull>,
);

/// A timer in quadrature encoder mode (set up by the HAL's `Qei`, then
/// given its input filter) as the drivers' 16-bit counter.
///
/// TIM2 is 32-bit: its low 16 bits wrap modulo 65536 like TIM3's counter,
/// which is all the driver needs.
pub struct TimerCounter<TIM: qei::Instance> {
    tim: TIM,
    _pins: QeiPins<TIM>,
}

/// The encoder timers' counter and input-filter registers.
pub trait EncoderTimer: qei::Instance {
    /// Sets `IC1F` and `IC2F` (the counter keeps running).
    fn set_input_filter(&mut self, filter: IcFilter);
    /// The counter's low 16 bits.
    fn count16(&self) -> u16;
}

macro_rules! encoder_timer {
    ($($tim:ty),*) => {$(
        impl EncoderTimer for $tim {
            fn set_input_filter(&mut self, filter: IcFilter) {
                let f = filter.code();
                self.ccmr1_input()
                    .modify(|_, w| w.ic1f().set(f).ic2f().set(f));
            }
            fn count16(&self) -> u16 {
                self.cnt().read().bits() as u16
            }
        }
    )*};
}
encoder_timer!(pac::TIM2, pac::TIM3);

impl<TIM: EncoderTimer> TimerCounter<TIM> {
    /// Takes the set-up encoder timer back from the HAL and gives its
    /// inputs the filter.
    fn new(qei: Qei<TIM>, filter: IcFilter) -> Self {
        let (mut tim, pins) = qei.release();
        tim.set_input_filter(filter);
        TimerCounter { tim, _pins: pins }
    }
}

impl<TIM: EncoderTimer> QuadratureCounter for TimerCounter<TIM> {
    fn count(&mut self) -> u16 {
        self.tim.count16()
    }
}

/// The wheel encoders.
pub type Encoders = QuadratureEncoders<TimerCounter<pac::TIM2>, TimerCounter<pac::TIM3>>;
/// The drive motors.
pub type Motors =
    DriveMotors<PwmChannel<pac::TIM4, 2>, PA8<Output>, PwmChannel<pac::TIM4, 3>, PC7<Output>>;
/// The camera's byte stream.
#[cfg(not(feature = "camera-i2c"))]
pub type CameraReader = RingReader<CAMERA_RING>;
/// The camera's I2C bus (feature `camera-i2c`).
#[cfg(feature = "camera-i2c")]
pub type CameraBus = stm32f4xx_hal::i2c::I2c<pac::I2C2>;
/// The camera, on the UART or (feature `camera-i2c`) on I2C, behind the
/// same frame parser.
#[cfg(not(feature = "camera-i2c"))]
pub type Camera = robot_drivers::sensor::uart::UartCamera<CameraReader>;
/// The camera, on the UART or (feature `camera-i2c`) on I2C, behind the
/// same frame parser.
#[cfg(feature = "camera-i2c")]
pub type Camera = robot_drivers::sensor::i2c::I2cCamera<CameraBus>;
/// The I2C camera's bus clock.
#[cfg(feature = "camera-i2c")]
pub const CAMERA_I2C_HZ: u32 = 400_000;
/// The HIL link's transmitter.
#[cfg(feature = "hil-link")]
pub type HilTx = BlockingTx<pac::USART2>;

/// Why the board could not start.
#[derive(Clone, Copy, Debug, defmt::Format)]
pub enum InitError {
    /// The peripherals were taken already.
    Taken,
    /// A USART refused its configuration.
    #[cfg_attr(
        all(feature = "camera-i2c", not(feature = "hil-link")),
        allow(dead_code)
    )]
    Serial,
    /// TIM5 refused the control rate.
    Timer,
    /// The motor configuration is invalid.
    Motor(MotorConfigError),
}

/// The robot's wiring: which way the encoders count and the motors turn.
#[derive(Clone, Copy, Debug)]
pub struct Wiring {
    /// Encoder directions.
    pub encoders: EncoderConfig,
    /// Motor duty mapping.
    pub motors: MotorConfig,
    /// The left bridge drives backward with DIR high.
    pub invert_left_motor: bool,
    /// The right bridge drives backward with DIR high (a mirrored motor).
    pub invert_right_motor: bool,
}

/// Everything the application drives.
pub struct Board {
    /// The wheel encoders (TIM2, TIM3).
    pub encoders: Encoders,
    /// The drive motors (TIM4 CH3/CH4 and two DIR pins), stopped.
    pub motors: Motors,
    /// The camera (USART1, or I2C2 with the feature `camera-i2c`).
    pub camera: Camera,
    /// The independent watchdog, not yet started.
    pub watchdog: IndependentWatchdog,
    /// The HIL link's transmitter (USART2); its received bytes are in
    /// [`HIL_RX`]. Only the HIL build brings USART2 up.
    #[cfg(feature = "hil-link")]
    pub hil_tx: HilTx,
    /// The green LED LD2.
    pub led: PA5<Output>,
}

impl Board {
    /// Brings the board up: clocks, debug in sleep, cycle counter, encoders,
    /// PWM (duty 0), DIR pins, USART1 and USART2 with receive interrupts,
    /// and the 10 Hz control tick.
    pub fn init(wiring: &Wiring) -> Result<Board, InitError> {
        let dp = pac::Peripherals::take().ok_or(InitError::Taken)?;
        let mut cp = cortex_m::Peripherals::take().ok_or(InitError::Taken)?;

        // Keep the debug port (RTT for defmt) reachable while the core
        // sleeps in `wfi` between steps.
        dp.DBGMCU.cr().modify(|_, w| w.dbg_sleep().set_bit());
        cp.DCB.enable_trace();
        cp.DWT.enable_cycle_counter();

        let mut rcc = dp.RCC.freeze(
            RccConfig::hsi()
                .sysclk(SYSCLK_HZ.Hz())
                .hclk(SYSCLK_HZ.Hz())
                .pclk1((SYSCLK_HZ / 2).Hz())
                .pclk2(SYSCLK_HZ.Hz()),
        );
        let gpioa = dp.GPIOA.split(&mut rcc);
        let gpiob = dp.GPIOB.split(&mut rcc);
        let gpioc = dp.GPIOC.split(&mut rcc);

        // Encoders: most motor encoders are open-collector (Hall) or push-
        // pull; the internal pull-ups (~40 kΩ) suit both.
        let filter = crate::robot::encoder_filter();
        let left_qei = Qei::new(
            dp.TIM2,
            (
                gpioa.pa0.internal_pull_up(true),
                gpioa.pa1.internal_pull_up(true),
            ),
            &mut rcc,
        );
        let right_qei = Qei::new(
            dp.TIM3,
            (
                // PB4 comes out of reset as NJTRST (AF0); SWD does not use it.
                gpiob.pb4.into_input().internal_pull_up(true),
                gpiob.pb5.internal_pull_up(true),
            ),
            &mut rcc,
        );
        let encoders = QuadratureEncoders::new(
            TimerCounter::new(left_qei, filter),
            TimerCounter::new(right_qei, filter),
            wiring.encoders,
        );

        // Motors: DIR pins low and duty 0 before the outputs are enabled.
        let (_pwm, (_, _, ch3, ch4)) = dp.TIM4.pwm_hz(PWM_HZ.Hz(), &mut rcc);
        let mut left_pwm = ch3.with(gpiob.pb8);
        let mut right_pwm = ch4.with(gpiob.pb9);
        left_pwm.set_duty(0);
        right_pwm.set_duty(0);
        left_pwm.enable();
        right_pwm.enable();
        let left_dir = gpioa.pa8.into_push_pull_output();
        let right_dir = gpioc.pc7.into_push_pull_output();
        let map = DutyMap::new(wiring.motors).map_err(InitError::Motor)?;
        let motors = DriveMotors::new(
            map,
            HBridge::new(left_pwm, left_dir, wiring.invert_left_motor),
            HBridge::new(right_pwm, right_dir, wiring.invert_right_motor),
        );

        // Camera: receive only (the module streams; it needs no commands).
        #[cfg(any(not(feature = "camera-i2c"), feature = "hil-link"))]
        let serial_config = |baud: u32| serial::Config::default().baudrate(baud.bps());
        #[cfg(not(feature = "camera-i2c"))]
        let camera = {
            let mut camera_rx: Rx<pac::USART1, u8> = dp
                .USART1
                .rx(gpioa.pa10, serial_config(CAMERA_BAUD), &mut rcc)
                .map_err(|_| InitError::Serial)?;
            camera_rx.listen();
            critical_section::with(|cs| CAMERA_UART.borrow(cs).replace(Some(camera_rx)));
            unmask(pac::Interrupt::USART1);
            robot_drivers::sensor::uart::UartCamera::new(RingReader::new(&CAMERA_RX))
        };
        // Or on I2C2: SCL D6 (PB10), SDA D3 (PB3, AF9 on the F401); the
        // module needs its own pull-ups (2.2–4.7 kΩ to 3V3) at 400 kHz.
        #[cfg(feature = "camera-i2c")]
        let camera = {
            let bus = stm32f4xx_hal::i2c::I2c::new(
                dp.I2C2,
                // PB3 comes out of reset as JTDO (AF0); SWD does not use it.
                (gpiob.pb10, gpiob.pb3.into_input()),
                CAMERA_I2C_HZ.Hz(),
                &mut rcc,
            );
            robot_drivers::sensor::i2c::I2cCamera::new(
                bus,
                robot_drivers::sensor::i2c::DEFAULT_ADDRESS,
            )
        };
        let watchdog = IndependentWatchdog::new(dp.IWDG);
        // A debugger halting the core must not reset it.
        watchdog.stop_on_debug(&dp.DBGMCU, true);

        // HIL link: the ST-LINK's virtual COM port.
        #[cfg(feature = "hil-link")]
        let hil_tx = {
            let hil: serial::Serial<pac::USART2, u8> = dp
                .USART2
                .serial((gpioa.pa2, gpioa.pa3), serial_config(HIL_BAUD), &mut rcc)
                .map_err(|_| InitError::Serial)?;
            let (hil_tx, mut hil_rx) = hil.split();
            hil_rx.listen();
            critical_section::with(|cs| HIL_UART.borrow(cs).replace(Some(hil_rx)));
            unmask(pac::Interrupt::USART2);
            BlockingTx::new(hil_tx)
        };

        crate::tick::start(dp.TIM5, &mut rcc).map_err(|_| InitError::Timer)?;

        Ok(Board {
            encoders,
            motors,
            camera,
            watchdog,
            #[cfg(feature = "hil-link")]
            hil_tx,
            led: gpioa.pa5.into_push_pull_output(),
        })
    }
}

/// Enables an interrupt in the NVIC.
pub fn unmask(irq: pac::Interrupt) {
    #[allow(unsafe_code)]
    // SAFETY: unmasking can break critical sections that work by masking
    // interrupts in the NVIC; this firmware has none. Its critical sections
    // are `critical-section-single-core` (PRIMASK), and the handlers touch
    // only atomics and data behind `critical_section::Mutex`.
    unsafe {
        cortex_m::peripheral::NVIC::unmask(irq)
    }
}

#[cfg(not(feature = "camera-i2c"))]
#[interrupt]
fn USART1() {
    critical_section::with(|cs| {
        if let Some(rx) = CAMERA_UART.borrow_ref_mut(cs).as_mut() {
            drain_rx(rx, &CAMERA_RX);
        }
    });
}

#[cfg(feature = "hil-link")]
#[interrupt]
fn USART2() {
    critical_section::with(|cs| {
        if let Some(rx) = HIL_UART.borrow_ref_mut(cs).as_mut() {
            drain_rx(rx, &HIL_RX);
        }
    });
}
